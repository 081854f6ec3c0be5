"""The GPU layer: the only vkclouds code that imports `vulkan`."""

from vkclouds.gpu._vk import GpuObject, live_bytes, live_objects
from vkclouds.gpu.commands import CommandBuffer, TimestampQueries, one_time_commands, transition
from vkclouds.gpu.context import Context, list_devices
from vkclouds.gpu.memory import Buffer, Image, Sampler, volume_image
from vkclouds.gpu.pipelines import Binding, ComputePipeline, GraphicsPipeline, GraphicsState

__all__ = [
    "Binding",
    "Buffer",
    "GpuObject",
    "live_bytes",
    "CommandBuffer",
    "ComputePipeline",
    "Context",
    "GraphicsPipeline",
    "GraphicsState",
    "Image",
    "Sampler",
    "TimestampQueries",
    "list_devices",
    "live_objects",
    "one_time_commands",
    "transition",
    "volume_image",
]
