"""The mesh bake's GPU side (glsl/mesh_bake.comp): the cloud material's displacement of welded
points, with the noise, layers and time of a config, on the renderer's own noise volume and
frame uniforms, so the baked points are the ones the tessellated pipeline draws (the same
function of glsl/include/mesh.glsl)."""

from __future__ import annotations

import numpy as np

from vkclouds.gpu import ComputePipeline, GpuObject, one_time_commands
from vkclouds.gpu.memory import storage_input, storage_output
from vkclouds.gpu.pipelines import reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.scene.contracts import (
    BAKE_GROUP,
    BAKE_PUSH,
    BAKED_BINDING,
    FRAME_BINDING,
    LAYER_COUNT,
    LOOK,
    MESH_STRIDE,
    POINTS_BINDING,
    VOLUME_BINDING,
)
from vkclouds.scene.layouts import frame_uniforms

BAKE_SHADER = "mesh_bake.comp"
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
