"""The Worley volume on the GPU: glsl/noise.comp dispatched into a device-local 3D image
(REPEAT/trilinear sampler for the renderer), read back to numpy, channel means measured,
and reused from the content-addressed cache when the parameters match."""

from __future__ import annotations

import hashlib
import logging
import math
import time

import numpy as np

from vkclouds.errors import DeviceLimitError
from vkclouds.gpu import CommandBuffer, ComputePipeline, GpuObject, Sampler, TimestampQueries, transition, volume_image
from vkclouds.gpu.pipelines import reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.noise_params import MAPPINGS, NoiseParams, channel_key, channel_means, to_float
from vkclouds.progress import enabled, progress
from vkclouds.scene.contracts import CHANNELS, INVERT, MAPPING, NOISE_OUT_BINDING, NOISE_PUSH, SUBSAMPLES, TANGENT
from vkclouds.worley import cache

log = logging.getLogger("vkclouds.worley")
SHADER = "noise.comp"
PUSH = NOISE_PUSH.dtype  # glsl/noise.comp's push constants (vkclouds/scene/contracts.py)


def workgroup_size(ctx) -> tuple[int, int, int]:
    """llvmpipe vectorises along x only, so a long x row fills its lanes (docs/ARCHITECTURE.md, "Facts about llvmpipe"); on a
    GPU a compact 4x4x4 block keeps a warp's voxels, and so their kept-cell counts, alike."""
    return (64, 1, 1) if ctx.is_cpu else (4, 4, 4)


def push_constants(p: NoiseParams) -> bytes:
    cells = list(p.cells) + [1] * (4 - p.channels)
    keys = []
    for ch in range(4):
        keys += list(channel_key(p.seed, ch)) + [0]
    key = np.array(keys, np.uint32).reshape(4, 4)
    return np.array(((*p.origin, p.size), cells, key), PUSH).tobytes()


def shader_digest() -> str:
    return hashlib.sha256(load_spirv(SHADER)).hexdigest()[:16]


class NoiseGenerator(GpuObject):
    """One specialised compute pipeline (S, channel count, mapping, invert are compiled in)."""

    def __init__(self, ctx, params: NoiseParams, local_size: tuple[int, int, int] | None = None):
        self.ctx = ctx
        self.params = params.validate(ctx.limits.maxImageDimension3D)
        self.local = tuple(local_size) if local_size else workgroup_size(ctx)
        lim = ctx.limits
        most = tuple(int(lim.maxComputeWorkGroupSize[i]) for i in range(3))
        if any(a > b for a, b in zip(self.local, most, strict=True)) or math.prod(self.local) > lim.maxComputeWorkGroupInvocations:
            raise DeviceLimitError(
                f"workgroup size {'x'.join(map(str, self.local))} is beyond {ctx.device_name}'s limits "
                f"(at most {'x'.join(map(str, most))} and {lim.maxComputeWorkGroupInvocations} invocations a group)"
            )
        spec = {
            0: self.local[0],
            1: self.local[1],
            2: self.local[2],
            SUBSAMPLES.id: params.supersample,
            CHANNELS.id: params.channels,
            MAPPING.id: MAPPINGS.index(params.mapping),
            INVERT.id: bool(params.invert),
        }
        t0 = time.perf_counter()
        super().__init__(ctx, "the noise generator")
        try:
            self.pipeline = self.keep(
                ComputePipeline(
                    ctx, SHADER, reflected_bindings({SHADER: load_spirv(SHADER)}), push_size=PUSH.itemsize, spec=spec, max_sets=1, dispatch_base=True
                )
            )
        except BaseException:
            self.close()
            raise
        log.debug("noise pipeline created in %.3f s", time.perf_counter() - t0)
        self.set = self.pipeline.layout.allocate_set()
        self.bound = None

    def groups(self) -> tuple[int, int, int]:
        n = self.params.size
        lx, ly, lz = self.local
        return (-(-n // lx), -(-n // ly), -(-n // lz))

    def record(
        self,
        cmd: CommandBuffer,
        image,
        params: NoiseParams | None = None,
        queries: TimestampQueries | None = None,
        slab: tuple[int, int] | None = None,
    ) -> None:
        """Record the dispatch that fills ``image`` and leaves it ready for sampling; or, with
        ``slab`` (first z workgroup, count), that part of it (the image goes to GENERAL before
        the first slab and to SHADER_READ_ONLY after the last: slabs write disjoint texels)."""
        self.alive()
        p = params or self.params
        if self.bound is not image:
            self.set.write_image(NOISE_OUT_BINDING.binding, image)
            self.bound = image
        gx, gy, gz = self.groups()
        first, count = (0, gz) if slab is None else slab
        last = first + count == gz
        if first == 0:
            transition(cmd, image, "VK_IMAGE_LAYOUT_GENERAL")
            if queries is not None:  # the timestamps span all the slabs (one queue, one timebase)
                queries.reset(cmd)
                queries.write(cmd, 0)
        self.pipeline.dispatch(cmd, (gx, gy, count), self.set, push_constants(p), base=None if slab is None else (0, 0, first))
        if last:
            if queries is not None:
                queries.write(cmd, 1)
            transition(cmd, image, "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")


class NoiseVolume(GpuObject):
    """The generated volume: GPU image + sampler for the renderer (it owns both), the stored
    texels and the channel means."""

    def __init__(self, ctx, params: NoiseParams, image, sampler, data: np.ndarray, means, *, from_cache: bool = False, timings: dict | None = None):
        super().__init__(ctx, "the noise volume")
        self.params = params
        self.image, self.sampler = self.keep(image), self.keep(sampler)
        self.data = data  # stored texels [z, y, x, channel] (channels = len(cells))
        self.means = tuple(means)
        self.from_cache = from_cache
        self.timings = timings or {}

    def as_float(self) -> np.ndarray:
        return to_float(self.data)

    def spread(self, channel: int = 0) -> float:
        """Largest |value - mean| in the channel: bounds how far the displacement moves a vertex."""
        f = to_float(self.data[..., channel])
        m = self.means[channel]
        return float(max(m - f.min(), f.max() - m))


PROGRESS_SAMPLES = 1 << 28  # sub-samples (voxels x supersample^3) from which a volume shows a progress bar


def slabs(gen: NoiseGenerator, parts: int = 32) -> list[tuple[int, int]]:
    """(first z workgroup, count) runs that split the dispatch into about ``parts`` slabs."""
    gz = gen.groups()[2]
    step = max(1, -(-gz // parts))
    return [(z, min(step, gz - z)) for z in range(0, gz, step)]


def progress_slabs(gen: NoiseGenerator):
    """The slabs to dispatch under a progress bar: for a big volume on a terminal (not --quiet);
    None: one dispatch."""
    if gen.params.subsamples < PROGRESS_SAMPLES or not enabled():
        return None
    parts = slabs(gen)
    return progress(parts, total=len(parts), desc="noise", unit="slab")


def generate(ctx, params: NoiseParams, *, use_cache: bool = True) -> NoiseVolume:
    """Generate (or fetch from the cache) the volume for ``params`` on ``ctx``'s device."""
    p = params.validate(ctx.limits.maxImageDimension3D)
    shape = (p.size, p.size, p.size, p.channels)
    key = p.cache_key(shader_digest())
    timings: dict = {}
    image = volume_image(ctx, p.size, p.stored)
    try:
        hit = cache.load(key, shape, p.dtype, p) if use_cache else None
        if hit is not None:
            data, means = hit
            t0 = time.perf_counter()
            full = np.zeros(shape[:3] + (image.components,), p.dtype)
            full[..., : p.channels] = data
            image.upload(full)
            timings["upload_s"] = time.perf_counter() - t0
            log.info("noise volume %s from the cache", key)
        else:
            gen = NoiseGenerator(ctx, p)
            queries = TimestampQueries(ctx, 2)
            cmd = CommandBuffer(ctx)
            try:
                t0 = time.perf_counter()
                # a big volume on a terminal: in z slabs, a progress bar step each
                for slab in progress_slabs(gen) or [None]:
                    cmd.begin()
                    gen.record(cmd, image, p, queries, slab=slab)
                    cmd.end()
                    cmd.submit_and_wait("the noise dispatch")
                timings["gpu_s"] = queries.seconds()
                timings["wall_s"] = time.perf_counter() - t0
            finally:
                cmd.close()
                queries.close()
                gen.close()
            t0 = time.perf_counter()
            data = np.ascontiguousarray(image.readback()[..., : p.channels])
            timings["readback_s"] = time.perf_counter() - t0
            means = channel_means(data)
            if use_cache:
                cache.store(key, data, means, p)
        sampler = Sampler(ctx, repeat=True, linear=True)
    except BaseException:
        image.close()
        raise
    return NoiseVolume(ctx, p, image, sampler, data, tuple(means), from_cache=hit is not None, timings=timings)


TANGENT_STEP = TANGENT.value  # the seed's tap offset along the tangent and binormal, in texture periods


def shift_along(d: np.ndarray, axis: int, shift: float) -> np.ndarray:
    """``d`` sampled ``shift`` voxels further along ``axis``, periodically, linearly
    interpolated (what a REPEAT/linear sampler returns at a voxel centre so moved)."""
    whole = int(np.floor(shift))
    frac = shift - whole
    return (1.0 - frac) * np.roll(d, -whole, axis) + frac * np.roll(d, -whole - 1, axis)


def sea_texels(volume: NoiseVolume) -> np.ndarray:
    """[z, y, x, 4] float16 the sea samples once a layer instead of three times: the first
    channel, and its differences to the taps one TANGENT_STEP along the tangent (+u), the
    binormal (-w) (glsl/include/sea.glsl) and up (+v: glsl/cloud_mesh.frag, whose surfaces face
    every way). Filtering is linear, so a trilinear sample of these
    differences is the difference of the samples, up to one more linear filter of the far tap."""
    d = to_float(volume.data[..., 0]).astype(np.float32)
    step = TANGENT_STEP * d.shape[2]
    out = np.zeros(d.shape + (4,), np.float16)
    out[..., 0] = d
    out[..., 1] = d - shift_along(d, 2, step)
    out[..., 2] = d - shift_along(d, 0, -step)
    out[..., 3] = d - shift_along(d, 1, TANGENT_STEP * d.shape[1])  # along +v: the cloud meshes' third axis
    return out
