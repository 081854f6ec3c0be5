"""vkclouds: stylised, animated cloud backgrounds rendered with Vulkan (the "Lucky Bioms: Clouds" technique).

The Python API (vkclouds/api.py) at the top level: ``vkclouds.render(...)`` and
``vkclouds.noise(...)`` and ``vkclouds.skybox(...)`` return arrays, ``vkclouds.Renderer`` renders many frames on one context,
and the error family (vkclouds/errors.py) lets a caller ``except vkclouds.ConfigError``.

The API's names are loaded on first use (a module ``__getattr__``): ``import vkclouds.errors``
or ``import vkclouds`` alone loads neither the Vulkan bindings nor the engines.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from vkclouds._version import __version__
from vkclouds.errors import (
    ConfigError,
    DeviceLimitError,
    DeviceUnsuitable,
    ExtraMissing,
    NoVulkanDriver,
    OutputError,
    RendererClosed,
    ShaderError,
    ToolMissing,
    UsageError,
    ValidationFailure,
    VkcloudsError,
    VulkanError,
)

if TYPE_CHECKING:  # (what the names below are, for type checkers and editors)
    from vkclouds.api import Renderer, list_presets, load_preset, noise, params, render, skybox

# the API's names, imported from vkclouds/api.py on first use
_API = ("render", "noise", "skybox", "Renderer", "list_presets", "load_preset", "params")


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module("vkclouds.api"), name)
        globals()[name] = value  # once: later lookups are plain attributes
        return value
    raise AttributeError(f"module 'vkclouds' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


__all__ = [
    "__version__",
    "render",
    "noise",
    "skybox",
    "Renderer",
    "list_presets",
    "load_preset",
    "params",
    "VkcloudsError",
    "ConfigError",
    "UsageError",
    "NoVulkanDriver",
    "DeviceUnsuitable",
    "DeviceLimitError",
    "VulkanError",
    "ShaderError",
    "OutputError",
    "RendererClosed",
    "ToolMissing",
    "ExtraMissing",
    "ValidationFailure",
]
