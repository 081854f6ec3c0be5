"""The bakes' GPU side. The mesh bake (glsl/mesh_bake.comp): the cloud material's displacement of
welded points, with the noise, layers and time of a config, on the renderer's own noise volume
and frame uniforms, so the baked points are the ones the tessellated pipeline draws (the same
function of glsl/include/mesh.glsl). The volume bake (glsl/sea_bake.comp): the cloud sea's
surface height over a grid of plane points, by the sea's own function (glsl/include/sea.glsl)
on the renderer's noise planes and weather map."""

from __future__ import annotations

import numpy as np

from vkclouds.gpu import ComputePipeline, GpuObject, one_time_commands
from vkclouds.gpu.commands import compute_to_compute_barrier
from vkclouds.gpu.memory import storage_input, storage_output
from vkclouds.gpu.pipelines import reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.scene.contracts import (
    BAKE_GROUP,
    BAKE_PUSH,
    BAKED_BINDING,
    FRAME_BINDING,
    HEIGHTS_BINDING,
    LAYER_COUNT,
    LOOK,
    MESH_STRIDE,
    PLANES_BINDING,
    POINTS_BINDING,
    SEA_BAKE_GROUP,
    SEA_BAKE_PUSH,
    VOLUME_BINDING,
    WEATHER_BINDING,
)
from vkclouds.scene.layouts import frame_uniforms

BAKE_SHADER = "mesh_bake.comp"
SEA_BAKE_SHADER = "sea_bake.comp"
CHUNK = 1 << 20  # points a dispatch (their buffers stay far inside maxStorageBufferRange)


class MeshBakePass(GpuObject):
    """Displaces points by ``renderer``'s noise volume (a CloudRenderer; its first frame slot's
    uniforms are rewritten, so no frame may be in flight)."""

    def __init__(self, ctx, renderer, layers: int, aperiodic: bool = False):
        super().__init__(ctx, "the mesh bake")
        self.renderer = renderer
        try:
            code = load_spirv(BAKE_SHADER)
            self.pipeline = self.keep(
                ComputePipeline(
                    ctx,
                    code,
                    reflected_bindings({BAKE_SHADER: code}),
                    push_size=BAKE_PUSH.dtype.itemsize,
                    spec={LAYER_COUNT.id: int(layers), LOOK.id: 1 if aperiodic else 0},  # (of LOOK, only the aperiodic lookup is the bake's)
                    max_sets=1,
                    label="the mesh bake",
                )
            )
            self.set = self.pipeline.layout.allocate_set()
            self.set.write_buffer(FRAME_BINDING.binding, renderer.ubos[0])
            self.set.write_image(VOLUME_BINDING.binding, renderer.sea_image, renderer.volume.sampler)
        except BaseException:
            self.close()
            raise

    def run(self, cfg, camera, points: np.ndarray) -> np.ndarray:
        """``points`` [n, MESH_STRIDE] float32 (position, smooth normal, share, spacing) -> [n, 4]
        float32: the displaced position and the occlusion, at ``cfg``'s time."""
        r = self.renderer
        u = frame_uniforms(cfg, camera, (0, 0), r.volume.means[0], r.max_level, cfg.render.width, cfg.render.height, r.spread)
        r.ubos[0].write(u)
        points = np.ascontiguousarray(points, np.float32).reshape(-1, MESH_STRIDE.value)
        out = np.zeros((len(points), 4), np.float32)
        for first in range(0, len(points), CHUNK):
            part = points[first : first + CHUNK]
            n = len(part)
            src = storage_input(self.ctx, part, "the points to bake")
            try:
                dst = storage_output(self.ctx, 16 * n, "the baked points")
                try:
                    self.set.write_buffer(POINTS_BINDING.binding, src)
                    self.set.write_buffer(BAKED_BINDING.binding, dst)
                    push = np.array((n,), BAKE_PUSH.dtype).tobytes()
                    with one_time_commands(self.ctx, "baking a mesh") as cmd:
                        self.pipeline.dispatch(cmd, (-(-n // BAKE_GROUP.value), 1, 1), self.set, push)
                    out[first : first + n] = dst.read(np.float32)[: 4 * n].reshape(n, 4)
                finally:
                    dst.close()
            finally:
                src.close()
        return out


class SeaBakePass(GpuObject):
    """The cloud sea's surface heights (world y) over a grid of plane points, for ``cfg``'s look
    (its layers, formations, coverage and weather map) on ``renderer`` (a CloudRenderer; its
    first frame slot's uniforms and noise planes are rewritten, so no frame may be in flight)."""

    def __init__(self, ctx, renderer, cfg):
        super().__init__(ctx, "the volume bake")
        self.renderer = renderer
        try:
            self.look = renderer.look_for(cfg)
            code = load_spirv(SEA_BAKE_SHADER)
            self.pipeline = self.keep(
                ComputePipeline(
                    ctx,
                    code,
                    reflected_bindings({SEA_BAKE_SHADER: code}),
                    push_size=SEA_BAKE_PUSH.dtype.itemsize,
                    spec={LAYER_COUNT.id: len(cfg.clouds.layers), LOOK.id: self.look},
                    max_sets=1,
                    label="the volume bake",
                )
            )
            sampler, general = renderer.volume.sampler, "VK_IMAGE_LAYOUT_GENERAL"
            images = {
                VOLUME_BINDING.binding: (renderer.sea_image, sampler, None),
                PLANES_BINDING.binding: (renderer.slices.slices[0], sampler, general),
                HEIGHTS_BINDING.binding: (renderer.slices.heights[0], sampler, general),
                WEATHER_BINDING.binding: (renderer.weather_image, renderer.weather_sampler, None),
            }
            self.set = self.pipeline.layout.allocate_set()
            self.set.write_buffer(FRAME_BINDING.binding, renderer.ubos[0])
            for b in self.pipeline.layout.bindings:  # (those the shader reads: reflected_bindings)
                if b.binding in images:
                    image, samp, layout = images[b.binding]
                    self.set.write_image(b.binding, image, samp, layout=layout)
        except BaseException:
            self.close()
            raise

    def run(self, cfg, camera, origin: tuple[float, float], step: float, columns: int, rows: int) -> np.ndarray:
        """[rows, columns] float32: the surface's world y at x = origin[0] + i * step, z =
        origin[1] + j * step (row j, column i), at ``cfg``'s time; ``step`` is the band limit's
        cell (a layer of fewer than three steps a feature fades out)."""
        r = self.renderer
        u = frame_uniforms(cfg, camera, (0, 0), r.volume.means[0], r.max_level, cfg.render.width, cfg.render.height, r.spread)
        r.ubos[0].write(u)
        out = np.zeros((rows, columns), np.float32)
        per = max(1, CHUNK // columns)  # rows a dispatch
        g = SEA_BAKE_GROUP.value
        dst = storage_output(self.ctx, 4 * columns * min(per, rows), "the baked heights")
        try:
            self.set.write_buffer(BAKED_BINDING.binding, dst)
            for first in range(0, rows, per):
                n = min(per, rows - first)
                push = np.zeros((), SEA_BAKE_PUSH.dtype)
                push["origin"] = (origin[0], origin[1] + first * step)
                push["step"], push["columns"], push["rows"] = step, columns, n
                with one_time_commands(self.ctx, "baking the cloud sea") as cmd:
                    r.slices.dispatch(cmd, 0)
                    compute_to_compute_barrier(cmd)
                    self.pipeline.dispatch(cmd, (-(-columns // g), -(-n // g), 1), self.set, push.tobytes())
                out[first : first + n] = dst.read(np.float32)[: columns * n].reshape(n, columns)
        finally:
            dst.close()
        return out
