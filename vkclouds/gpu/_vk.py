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
# Every Vulkan handle vkclouds creates is counted here by kind when made and when destroyed,
# so a test (or `-v` logging) can prove that nothing leaks across thousands of frames.
_LIVE: Counter[str] = Counter()


def track(kind: str) -> None:
    _LIVE[kind] += 1


def untrack(kind: str) -> None:
    _LIVE[kind] -= 1
    if _LIVE[kind] == 0:
        del _LIVE[kind]


def live_objects() -> dict[str, int]:
    """Live Vulkan objects per kind (``{"VkBuffer": 2, ...}``); empty when everything is closed."""
    return {k: v for k, v in _LIVE.items() if v}
