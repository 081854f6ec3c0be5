"""Buffers, 2D/3D images and samplers: memory-type choice, limit checks before allocating,
upload from numpy and readback to numpy (honouring the copy's row pitch)."""

from __future__ import annotations

import math

import numpy as np

from vkclouds.errors import DeviceLimitError
from vkclouds.gpu import commands
from vkclouds.gpu._vk import GpuObject, call, vk
from vkclouds.gpu.commands import copy_buffer, one_time_commands, transition
from vkclouds.gpu.selection import VOLUME_FORMATS

# format name -> (numpy dtype, components); the texel size follows.
FORMAT_INFO = {
    "VK_FORMAT_R8_UNORM": (np.uint8, 1),
    "VK_FORMAT_R8G8B8A8_UNORM": (np.uint8, 4),
    "VK_FORMAT_R8G8B8A8_SRGB": (np.uint8, 4),
    "VK_FORMAT_B8G8R8A8_UNORM": (np.uint8, 4),
    "VK_FORMAT_B8G8R8A8_SRGB": (np.uint8, 4),
    "VK_FORMAT_R16_SFLOAT": (np.float16, 1),
    "VK_FORMAT_R16G16B16A16_SFLOAT": (np.float16, 4),
    "VK_FORMAT_R32_SFLOAT": (np.float32, 1),
    "VK_FORMAT_R32G32B32A32_SFLOAT": (np.float32, 4),
    "VK_FORMAT_R32G32B32A32_UINT": (np.uint32, 4),
    "VK_FORMAT_D32_SFLOAT": (np.float32, 1),
}

HOST = "host"
DEVICE = "device"


def _mib(n: int) -> str:
    return f"{n / 2**20:.1f} MiB"


class Buffer(GpuObject):
    """A VkBuffer with its own memory; ``memory=HOST`` maps it (coherent) for write()/read()."""

    def __init__(self, ctx, size: int, usage: int, memory: str = HOST, what: str = "a buffer"):
        self.size, self.what = int(size), what
        self.handle = self.memory = None
        if self.size <= 0:
            raise DeviceLimitError(f"{what}: size must be positive, got {self.size} bytes")
        if usage & vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT and self.size > ctx.limits.maxStorageBufferRange:
            raise DeviceLimitError(
                f"{what}: {_mib(self.size)} exceeds maxStorageBufferRange {_mib(ctx.limits.maxStorageBufferRange)} on {ctx.device_name}"
            )
        flags = (
            vk.VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | vk.VK_MEMORY_PROPERTY_HOST_COHERENT_BIT
            if memory == HOST
            else vk.VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT
        )
        info = vk.VkBufferCreateInfo(size=self.size, usage=usage, sharingMode=vk.VK_SHARING_MODE_EXCLUSIVE)
        super().__init__(ctx, what)
        dev = ctx.device
        try:
            # memory is registered first, so that it is freed after the buffer
            req_buf = call(vk.vkCreateBuffer, dev, info, None, what=f"creating {what} ({_mib(self.size)})")
            req = vk.vkGetBufferMemoryRequirements(dev, req_buf)
            mtype = ctx.memory_type(req.memoryTypeBits, flags, what)
            if req.size > ctx.heap_size(mtype):
                vk.vkDestroyBuffer(dev, req_buf, None)
                raise DeviceLimitError(f"{what}: {_mib(req.size)} exceeds the memory heap ({_mib(ctx.heap_size(mtype))}) of {ctx.device_name}")
            try:
                self.memory = _allocate(self, req.size, mtype, what)
            except BaseException:
                vk.vkDestroyBuffer(dev, req_buf, None)
                raise
            self.handle = self.own("VkBuffer", req_buf, lambda h: vk.vkDestroyBuffer(dev, h, None))
            call(vk.vkBindBufferMemory, dev, self.handle, self.memory, 0, what=f"binding memory for {what}")
            self._view = None
            if memory == HOST:
                # mapped once for its lifetime (coherent memory: no flush), unmapped before the
                # memory is freed: a frame's uniforms and index lists are a plain numpy copy
                mapped = call(vk.vkMapMemory, dev, self.memory, 0, self.size, 0, what=f"mapping {what}")
                self._view = np.frombuffer(mapped, dtype=np.uint8, count=self.size)
                self.own("mapping", self.memory, self._unmap)  # LIFO: unmapped before buffer and memory go
        except BaseException:
            self.close()
            raise

    def _unmap(self, memory) -> None:
        self._view = None
        vk.vkUnmapMemory(self.ctx.device, memory)

    def _host_view(self) -> np.ndarray:
        if self._view is None:
            raise DeviceLimitError(f"{self.what} is device-local: it has no host mapping")
        return self._view

    def write(self, data, offset: int = 0) -> None:
        self.alive()
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1)
        if offset + raw.nbytes > self.size:
            raise DeviceLimitError(f"{self.what}: write of {raw.nbytes} bytes at {offset} overflows {self.size}")
        self._host_view()[offset : offset + raw.nbytes] = raw

    def read(self, dtype=np.uint8, offset: int = 0, nbytes: int | None = None) -> np.ndarray:
        self.alive()
        nbytes = self.size - offset if nbytes is None else nbytes
        return self._host_view()[offset : offset + nbytes].copy().view(dtype)

    def readback(self, dtype=np.uint8) -> np.ndarray:
        """The whole buffer, host-visible or not (a device-local one through a staging copy)."""
        if self._view is not None:
            return self.read(dtype)

        staging = Buffer(self.ctx, self.size, vk.VK_BUFFER_USAGE_TRANSFER_DST_BIT, HOST, f"readback of {self.what}")
        try:
            with one_time_commands(self.ctx, f"reading back {self.what}") as cmd:
                copy_buffer(cmd, self, staging, self.size)
            return staging.read(dtype)
        finally:
            staging.close()


def _allocate(owner: GpuObject, size: int, mtype: int, what: str):
    """Device memory owned by ``owner`` (freed after everything it registers later)."""
    dev = owner.ctx.device
    info = vk.VkMemoryAllocateInfo(allocationSize=size, memoryTypeIndex=mtype)
    # inside the submissions' signal guard: a SIGTERM turned into an exception between the
    # allocation and its owner would leak the memory (a capture's per-frame readback buffers)
    with commands._submit_guard():
        mem = call(vk.vkAllocateMemory, dev, info, None, what=f"allocating {_mib(size)} for {what}")
        return owner.own("VkDeviceMemory", mem, lambda m: vk.vkFreeMemory(dev, m, None), nbytes=int(size))


class Image(GpuObject):
    """A device-local 2D or 3D image (or a 2D array of ``layers`` layers) with one view; tracks
    its layout for barriers."""

    def __init__(
        self,
        ctx,
        extent: tuple[int, int, int],
        fmt: str,
        usage: int,
        *,
        samples: int = 1,
        what: str = "an image",
        dim: int | None = None,
        layers: int = 1,
    ):
        self.ctx, self.what = ctx, what
        self.layers = int(layers)  # (set before the limits check; GpuObject registers below)
        self.handle = self.memory = self.view = None
        w, h, d = (int(x) for x in extent)
        self.extent = (w, h, d)
        self.dim = dim or (3 if d > 1 else 2)
        self.format_name = fmt
        self.format = getattr(vk, fmt)
        self.samples = samples
        self.layout = "VK_IMAGE_LAYOUT_UNDEFINED"
        self.is_depth = fmt.startswith("VK_FORMAT_D")
        self.aspect = vk.VK_IMAGE_ASPECT_DEPTH_BIT if self.is_depth else vk.VK_IMAGE_ASPECT_COLOR_BIT
        self.dtype, self.components = FORMAT_INFO[fmt]
        self.texel_size = np.dtype(self.dtype).itemsize * self.components
        self._check_limits(usage)
        itype = vk.VK_IMAGE_TYPE_3D if self.dim == 3 else vk.VK_IMAGE_TYPE_2D
        info = vk.VkImageCreateInfo(
            imageType=itype,
            format=self.format,
            extent=vk.VkExtent3D(width=w, height=h, depth=d),
            mipLevels=1,
            arrayLayers=self.layers,
            samples=samples,
            tiling=vk.VK_IMAGE_TILING_OPTIMAL,
            usage=usage,
            sharingMode=vk.VK_SHARING_MODE_EXCLUSIVE,
            initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
        )
        super().__init__(ctx, what)
        dev = ctx.device
        try:
            image = call(vk.vkCreateImage, dev, info, None, what=f"creating {what} {self.size_str()}")
            req = vk.vkGetImageMemoryRequirements(dev, image)
            try:
                mtype = ctx.memory_type(req.memoryTypeBits, vk.VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, what)
                self.memory = _allocate(self, req.size, mtype, what)
            except BaseException:
                vk.vkDestroyImage(dev, image, None)
                raise
            self.handle = self.own("VkImage", image, lambda h: vk.vkDestroyImage(dev, h, None))
            call(vk.vkBindImageMemory, dev, self.handle, self.memory, 0, what=f"binding memory for {what}")
            vinfo = vk.VkImageViewCreateInfo(
                image=self.handle,
                viewType=vk.VK_IMAGE_VIEW_TYPE_3D
                if self.dim == 3
                else vk.VK_IMAGE_VIEW_TYPE_2D_ARRAY
                if self.layers > 1
                else vk.VK_IMAGE_VIEW_TYPE_2D,
                format=self.format,
                subresourceRange=self.subresource_range(),
            )
            view = call(vk.vkCreateImageView, dev, vinfo, None, what=f"creating a view of {what}")
            self.view = self.own("VkImageView", view, lambda v: vk.vkDestroyImageView(dev, v, None))
        except BaseException:
            self.close()
            raise

    def size_str(self) -> str:
        w, h, d = self.extent
        return f"{w}x{h}x{d}" if self.dim == 3 else f"{w}x{h}" + (f", {self.layers} layers" if self.layers > 1 else "")

    def _check_limits(self, usage: int) -> None:
        ctx, lim = self.ctx, self.ctx.limits
        w, h, d = self.extent
        if min(w, h, d) < 1:
            raise DeviceLimitError(f"{self.what}: size {self.size_str()} must be at least 1 in every axis")
        cap = lim.maxImageDimension3D if self.dim == 3 else lim.maxImageDimension2D
        capname = "maxImageDimension3D" if self.dim == 3 else "maxImageDimension2D"
        if max(w, h, d) > cap:
            raise DeviceLimitError(f"{self.what}: size {self.size_str()} exceeds {capname} {cap} of {ctx.device_name}")
        itype = vk.VK_IMAGE_TYPE_3D if self.dim == 3 else vk.VK_IMAGE_TYPE_2D
        try:
            props = vk.vkGetPhysicalDeviceImageFormatProperties(ctx.physical_device, self.format, itype, vk.VK_IMAGE_TILING_OPTIMAL, usage, 0)
        except vk.VkErrorFormatNotSupported:
            raise DeviceLimitError(
                f"{self.what}: {self.format_name} {self.dim}D images with this usage are not supported by {ctx.device_name}"
            ) from None
        me = props.maxExtent
        if w > me.width or h > me.height or d > me.depth:
            raise DeviceLimitError(
                f"{self.what}: size {self.size_str()} exceeds the {self.format_name} limit {me.width}x{me.height}x{me.depth} of {ctx.device_name}"
            )
        if not props.sampleCounts & self.samples:
            raise DeviceLimitError(f"{self.what}: {self.samples}x MSAA is not supported for {self.format_name} on {ctx.device_name}")
        if self.layers > props.maxArrayLayers:
            raise DeviceLimitError(f"{self.what}: {self.layers} layers exceed maxArrayLayers {props.maxArrayLayers} of {ctx.device_name}")
        nbytes = w * h * d * self.layers * self.texel_size * self.samples
        if nbytes > props.maxResourceSize:
            raise DeviceLimitError(f"{self.what}: {_mib(nbytes)} exceeds maxResourceSize {_mib(props.maxResourceSize)} of {ctx.device_name}")
        mtype = ctx.memory_type(0xFFFFFFFF, vk.VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, self.what)
        if nbytes > ctx.heap_size(mtype):
            raise DeviceLimitError(f"{self.what}: {_mib(nbytes)} exceeds the device-local heap ({_mib(ctx.heap_size(mtype))}) of {ctx.device_name}")

    def subresource_range(self, aspect: int | None = None):
        return vk.VkImageSubresourceRange(
            aspectMask=self.aspect if aspect is None else aspect, baseMipLevel=0, levelCount=1, baseArrayLayer=0, layerCount=self.layers
        )

    def _row_pitch(self) -> int:
        """Bytes per row in staging copies: the device's optimal pitch alignment, a texel multiple."""
        align = max(1, int(self.ctx.limits.optimalBufferCopyRowPitchAlignment))
        step = math.lcm(align, self.texel_size)
        return -(-self.extent[0] * self.texel_size // step) * step

    def _region(self, pitch: int):
        w, h, d = self.extent
        return vk.VkBufferImageCopy(
            bufferOffset=0,
            bufferRowLength=pitch // self.texel_size,
            bufferImageHeight=h,
            imageSubresource=vk.VkImageSubresourceLayers(aspectMask=self.aspect, mipLevel=0, baseArrayLayer=0, layerCount=self.layers),
            imageOffset=vk.VkOffset3D(x=0, y=0, z=0),
            imageExtent=vk.VkExtent3D(width=w, height=h, depth=d),
        )

    def upload(self, array: np.ndarray, final_layout: str = "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL") -> None:
        """Copy ``array`` ([z, y, x(, c)] of this format's dtype; [layer, y, x(, c)] for an array)
        into the image."""
        self.alive()
        w, h, d = self.extent
        d *= self.layers  # layers follow each other in the buffer like depth slices
        arr = np.asarray(array, dtype=self.dtype).reshape(d, h, w, self.components)
        pitch = self._row_pitch()
        staged = np.zeros((d, h, pitch), np.uint8)
        staged[:, :, : w * self.texel_size] = np.ascontiguousarray(arr).view(np.uint8).reshape(d, h, -1)
        staging = Buffer(self.ctx, staged.nbytes, vk.VK_BUFFER_USAGE_TRANSFER_SRC_BIT, HOST, f"staging for {self.what}")
        try:
            staging.write(staged)
            region = self._region(pitch)
            with one_time_commands(self.ctx, f"uploading {self.what}") as cmd:
                transition(cmd, self, "VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL")
                vk.vkCmdCopyBufferToImage(cmd.handle, staging.handle, self.handle, vk.VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, [region])
                transition(cmd, self, final_layout)
        finally:
            staging.close()

    def readback(self, final_layout: str | None = None) -> np.ndarray:
        """The image as numpy ``[z, y, x, c]`` (3D), ``[layer, y, x, c]`` (an array) or ``[y, x, c]``
        (2D), padding rows stripped."""
        self.alive()
        if self.samples != 1:
            raise DeviceLimitError(f"{self.what}: a multisampled image must be resolved before readback")
        w, h, d = self.extent
        d *= self.layers
        pitch = self._row_pitch()
        staging = Buffer(self.ctx, pitch * h * d, vk.VK_BUFFER_USAGE_TRANSFER_DST_BIT, HOST, f"readback of {self.what}")
        try:
            keep = final_layout or self.layout
            with one_time_commands(self.ctx, f"reading back {self.what}") as cmd:
                transition(cmd, self, "VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL")
                vk.vkCmdCopyImageToBuffer(cmd.handle, self.handle, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, staging.handle, 1, [self._region(pitch)])
                if keep != "VK_IMAGE_LAYOUT_UNDEFINED":
                    transition(cmd, self, keep)
            raw = staging.read().reshape(d, h, pitch)[:, :, : w * self.texel_size]
        finally:
            staging.close()
        out = np.ascontiguousarray(raw).view(self.dtype).reshape(d, h, w, self.components)
        return out if self.dim == 3 or self.layers > 1 else out[0]


class Sampler(GpuObject):
    """A sampler; ``repeat=True, linear=True`` is the noise volume's REPEAT/trilinear sampler."""

    def __init__(self, ctx, *, repeat: bool = True, linear: bool = True):
        super().__init__(ctx, "a sampler")
        filt = vk.VK_FILTER_LINEAR if linear else vk.VK_FILTER_NEAREST
        mode = vk.VK_SAMPLER_ADDRESS_MODE_REPEAT if repeat else vk.VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE
        info = vk.VkSamplerCreateInfo(
            magFilter=filt,
            minFilter=filt,
            mipmapMode=vk.VK_SAMPLER_MIPMAP_MODE_LINEAR if linear else vk.VK_SAMPLER_MIPMAP_MODE_NEAREST,
            addressModeU=mode,
            addressModeV=mode,
            addressModeW=mode,
            maxLod=0.0,
        )
        dev = ctx.device
        try:
            self.handle = self.own(
                "VkSampler", call(vk.vkCreateSampler, dev, info, None, what="creating a sampler"), lambda h: vk.vkDestroySampler(dev, h, None)
            )
        except BaseException:
            self.close()
            raise


def sampled_image(ctx, extent: tuple[int, int, int], fmt: str, what: str) -> Image:
    """A 2D or 3D image shaders sample, filled by upload (a LUT)."""
    return Image(ctx, extent, fmt, vk.VK_IMAGE_USAGE_SAMPLED_BIT | vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT, what=what, dim=3 if extent[2] > 1 else 2)


def output_image(ctx, width: int, height: int, fmt: str, what: str) -> Image:
    """A single-sample 2D colour attachment that is read back."""
    return Image(ctx, (width, height, 1), fmt, vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT, what=what, dim=2)


def compute_image(ctx, width: int, height: int, fmt: str, what: str, layers: int = 1) -> Image:
    """A 2D image (an array of ``layers``) a compute pass writes (storage) and draws sample, kept
    in the GENERAL layout for both, so a frame's commands need a memory barrier between them and
    no transition."""
    usage = vk.VK_IMAGE_USAGE_STORAGE_BIT | vk.VK_IMAGE_USAGE_SAMPLED_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT  # (read back by tests)
    image = Image(ctx, (width, height, 1), fmt, usage, what=what, dim=2, layers=layers)
    try:
        with one_time_commands(ctx, f"preparing {what}") as cmd:
            transition(cmd, image, "VK_IMAGE_LAYOUT_GENERAL")
    except BaseException:
        image.close()
        raise
    return image


def volume_image(ctx, size: int, short_format: str, what: str = "the noise volume") -> Image:
    """A size^3 3D image a compute shader writes (storage) and the renderer samples."""
    usage = vk.VK_IMAGE_USAGE_STORAGE_BIT | vk.VK_IMAGE_USAGE_SAMPLED_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT | vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT
    return Image(ctx, (size, size, size), VOLUME_FORMATS[short_format], usage, what=what, dim=3)


def storage_buffer(ctx, nbytes: int, what: str = "a storage buffer") -> Buffer:
    """A device-local storage buffer (compute output that stays on the GPU)."""
    return Buffer(ctx, nbytes, vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, DEVICE, what)


def culled_buffer(ctx, nbytes: int, use: str, what: str) -> Buffer:
    """Written by the culling pass (storage) and read by the draws: ``use`` "indirect" (the
    commands and counts, host-visible so they can be read back cheaply) or "index" (the index
    lists, device-local); TRANSFER_SRC so tests can read it back."""
    usage, memory = {"indirect": (vk.VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT, HOST), "index": (vk.VK_BUFFER_USAGE_INDEX_BUFFER_BIT, DEVICE)}[use]
    return Buffer(ctx, nbytes, vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | vk.VK_BUFFER_USAGE_TRANSFER_SRC_BIT | usage, memory, what)


def draw_buffer(ctx, nbytes: int, use: str, what: str) -> Buffer:
    """A host-visible ``use`` ("vertex" or "index") buffer of ``nbytes``, rewritten per frame."""
    usage = {"vertex": vk.VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, "index": vk.VK_BUFFER_USAGE_INDEX_BUFFER_BIT}[use]
    return Buffer(ctx, max(16, int(nbytes)), usage, HOST, what)


def storage_output(ctx, nbytes: int, what: str) -> Buffer:
    """A host-visible storage buffer a compute pass writes and the host reads back."""
    return Buffer(ctx, max(16, int(nbytes)), vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, HOST, what)


def storage_input(ctx, data: np.ndarray, what: str) -> Buffer:
    """A device-local storage buffer holding ``data`` (static tables a compute pass reads),
    uploaded once through a staging buffer."""
    raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1)
    buf = Buffer(ctx, max(16, raw.nbytes), vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | vk.VK_BUFFER_USAGE_TRANSFER_DST_BIT, DEVICE, what)
    try:
        staging = Buffer(ctx, buf.size, vk.VK_BUFFER_USAGE_TRANSFER_SRC_BIT, HOST, f"staging for {what}")
        try:
            staging.write(raw)
            with one_time_commands(ctx, f"uploading {what}") as cmd:
                copy_buffer(cmd, staging, buf, buf.size)
        finally:
            staging.close()
    except BaseException:
        buf.close()
        raise
    return buf


def uniform_buffer(ctx, nbytes: int, what: str = "a uniform buffer") -> Buffer:
    """A host-visible, coherent uniform buffer, rewritten each frame."""
    return Buffer(ctx, nbytes, vk.VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, HOST, what)


def vertex_buffer(ctx, data: np.ndarray, what: str = "a vertex buffer") -> Buffer:
    """A vertex buffer holding ``data`` (host-visible: written once, read by the GPU)."""
    buf = Buffer(ctx, data.nbytes, vk.VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, HOST, what)
    buf.write(data)
    return buf


def index_buffer(ctx, count: int, what: str = "an index buffer") -> Buffer:
    """A host-visible uint32 index buffer of ``count`` indices, rewritten per frame."""
    return Buffer(ctx, 4 * max(1, count), vk.VK_BUFFER_USAGE_INDEX_BUFFER_BIT, HOST, what)
