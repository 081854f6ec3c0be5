"""vkclouds: stylised, animated cloud backgrounds rendered with Vulkan (the "Lucky Bioms: Clouds" technique).

The Python API (vkclouds/api.py) at the top level: ``vkclouds.render(...)`` and
``vkclouds.noise(...)`` and ``vkclouds.skybox(...)`` return arrays, ``vkclouds.Renderer`` renders many frames on one context,
and the error family (vkclouds/errors.py) lets a caller ``except vkclouds.ConfigError``.
"""

from vkclouds._version import __version__
from vkclouds.api import Renderer, list_presets, load_preset, noise, params, render, skybox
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
