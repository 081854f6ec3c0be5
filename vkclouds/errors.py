"""The user-facing error family: every failure a user can cause or meet is one of these.

The CLI prints ``str(error)`` as one stderr line and exits with status 2, so each message
must say what went wrong and what to do, in one line, without a traceback.
"""


class VkcloudsError(Exception):
    """Base of every error the CLI turns into one line and exit status 2."""

    exit_status = 2


class NoVulkanDriver(VkcloudsError):
    """No Vulkan loader, no ICD, or no physical device at all."""


class DeviceUnsuitable(VkcloudsError):
    """Devices exist but none (or not the one asked for) meets our requirements."""


class DeviceLimitError(VkcloudsError):
    """A requested size or format is beyond what the device can hold."""


class VulkanError(VkcloudsError):
    """A Vulkan call failed; the message names the call and what was being made."""


class ShaderError(VkcloudsError):
    """A SPIR-V module is missing, stale or rejected."""


class ConfigError(VkcloudsError):
    """A parameter is invalid; the message names the parameter and the allowed range."""


class UsageError(ConfigError):
    """The command line itself is wrong (unknown option, missing argument, bad number)."""


class RendererClosed(VkcloudsError):
    """A vkclouds.Renderer was used after close() (or after its ``with`` block)."""


class OutputError(VkcloudsError):
    """A file could not be written (unwritable path, full disk...)."""


class ToolMissing(VkcloudsError):
    """An external build tool (glslangValidator, spirv-val) is not installed."""


class ExtraMissing(VkcloudsError):
    """An optional dependency of the feature asked for is not installed (vkclouds/extras.py
    names the extra: pip install 'vkclouds[viewer]')."""


class ValidationFailure(VkcloudsError):
    """Validation layers reported errors or warnings while strict validation was on."""

    exit_status = 3
