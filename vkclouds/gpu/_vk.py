"""Imports the `vulkan` cffi bindings once, and wraps their errors into vkclouds errors.

Every other module of vkclouds.gpu imports ``vk`` from here, so a missing loader is reported
as one line naming the packages to install instead of an ``OSError`` traceback.
"""

from __future__ import annotations

import logging
from collections import Counter

from vkclouds.errors import NoVulkanDriver, VulkanError

log = logging.getLogger("vkclouds.gpu")

INSTALL_HINT = "install the Vulkan loader and a driver: apt-get install libvulkan1 mesa-vulkan-drivers"

try:
    import vulkan as vk  # noqa: F401  (re-exported)
    from vulkan import ffi  # noqa: F401
except (OSError, ImportError) as exc:  # the package dlopen()s libvulkan.so.1 at import time
    vk = None
    ffi = None
    _IMPORT_ERROR: Exception | None = exc
else:
    _IMPORT_ERROR = None


def require_vulkan():
    """Return the `vulkan` module, or raise NoVulkanDriver with the install line."""
    if vk is None:
        raise NoVulkanDriver(f"Vulkan loader libvulkan.so.1 not found ({_IMPORT_ERROR}); {INSTALL_HINT}")
    return vk


def vk_error_name(exc: BaseException) -> str:
    """VkErrorOutOfDeviceMemory -> VK_ERROR_OUT_OF_DEVICE_MEMORY (the package's exceptions carry no text)."""
    name = type(exc).__name__
    out = []
    for i, ch in enumerate(name):
        if ch.isupper() and i and not name[i - 1].isupper():
            out.append("_")
        out.append(ch.upper())
    return "".join(out).replace("V_K_", "VK_")


def call(fn, *args, what: str):
    """Call a Vulkan function; re-raise a failure as VulkanError naming the call and ``what``."""
    try:
        return fn(*args)
    except (vk.VkError, vk.VkException) as exc:
        raise VulkanError(f"{fn.__name__} failed with {vk_error_name(exc)} while {what}") from exc


# ---------------------------------------------------------------- live-object accounting
# Every Vulkan handle vkclouds creates is counted here by kind (and its memory in bytes) when made
# and when destroyed, so a test (or `-v` logging) can prove that nothing leaks across thousands of
# frames. Handles are registered through GpuObject.own(); Context's own handles through track().
_LIVE: Counter[str] = Counter()
_BYTES: Counter[str] = Counter()


def track(kind: str, nbytes: int = 0) -> None:
    _LIVE[kind] += 1
    _BYTES[kind] += nbytes


def untrack(kind: str, nbytes: int = 0) -> None:
    _LIVE[kind] -= 1
    _BYTES[kind] -= nbytes
    if _LIVE[kind] == 0:
        del _LIVE[kind]
        _BYTES.pop(kind, None)


def live_objects() -> dict[str, int]:
    """Live Vulkan objects per kind (``{"VkBuffer": 2, ...}``); empty when everything is closed."""
    return {k: v for k, v in _LIVE.items() if v}


def live_bytes() -> dict[str, int]:
    """Bytes held per kind of handle (device memory allocations: ``{"VkDeviceMemory": ...}``)."""
    return {k: v for k, v in _BYTES.items() if v}


class GpuObject:
    """The one owner of its Vulkan handles and child objects, and owned by exactly one owner (the
    Context, or the GpuObject that keep()s it). ``close()`` destroys children, then handles, in
    reverse order of creation; it is idempotent, and a method called after it raises a
    VulkanError naming the object (``self.alive()``)."""

    def __init__(self, ctx, label: str):
        self.ctx, self.label = ctx, label
        self._handles: list[tuple[str, object, object, int]] = []  # (kind, handle, destroy(handle), bytes), LIFO
        self._kept: list[GpuObject] = []
        self._closed = False
        self._owner = ctx
        ctx.adopt(self)

    def own(self, kind: str, handle, destroy, nbytes: int = 0):
        """Register ``handle`` (destroyed with ``destroy(handle)`` at close); returns it."""
        self._handles.append((kind, handle, destroy, nbytes))
        track(kind, nbytes)
        return handle

    def keep(self, child: GpuObject) -> GpuObject:
        """Take ``child`` over from its owner: it is closed with this object (before its handles)."""
        if child._owner is not None:
            child._owner.release(child)
        child._owner = self
        self._kept.append(child)
        return child

    def release(self, child: GpuObject) -> None:
        if child in self._kept:
            self._kept.remove(child)

    @property
    def closed(self) -> bool:
        return self._closed

    def alive(self) -> None:
        if self._closed:
            raise VulkanError(f"{self.label} was used after close()")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._before_close()
            for child in reversed(list(self._kept)):  # a snapshot: a child that misbehaves cannot make this loop
                child.close()
            self._kept.clear()
            while self._handles:
                kind, handle, destroy, nbytes = self._handles.pop()
                destroy(handle)
                untrack(kind, nbytes)
        finally:
            owner, self._owner = self._owner, None
            if owner is not None:
                owner.release(self)

    def _before_close(self) -> None:
        """Hook: what must happen before the handles go (waiting for pending GPU work)."""
