"""vkclouds: stylised, animated cloud backgrounds rendered with Vulkan (the "Lucky Bioms: Clouds" technique)."""

__version__ = "0.1.0"


# ``vkclouds.noise(...)`` and ``vkclouds.render(...)`` are the subpackages of those names, made
# callable (vkclouds/noise/__init__.py, vkclouds/render/__init__.py)
_API = ("Renderer", "list_presets", "load_preset", "params")
# the error family (vkclouds/errors.py), at the top level too: ``except vkclouds.ConfigError``
from vkclouds.errors import (  # noqa: E402
    ConfigError,
    DeviceLimitError,
    DeviceUnsuitable,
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

__all__ = ["render", "noise", *_API, "VkcloudsError", "ConfigError", "UsageError", "NoVulkanDriver", "DeviceUnsuitable",
           "DeviceLimitError", "VulkanError", "ShaderError", "OutputError", "RendererClosed", "ToolMissing", "ValidationFailure"]


def __getattr__(name):  # the Python API (vkclouds/api.py), imported on first use so the CLI starts fast
    if name in _API:
        from vkclouds import api

        return getattr(api, name)
    raise AttributeError(f"module 'vkclouds' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


from vkclouds import noise, render  # noqa: E402,F401  (so that both calls work without another import)
