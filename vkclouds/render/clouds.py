"""The cloud renderer and ``record_frame``, the one draw path of capture, benchmark and viewer.

Per frame the CPU snaps the plane origin to the camera, culls whole chunks of the disc against
the frustum (the control shader would otherwise run over every patch), writes the frame
uniforms, and records: the tessellated plane, chunk by chunk, then the sky where nothing is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vkclouds.gpu import Binding, GraphicsPipeline, GraphicsState
from vkclouds.gpu.commands import bind_vertex_buffer, draw
from vkclouds.gpu.memory import uniform_buffer, vertex_buffer
from vkclouds.gpu.pipelines import PipelineLayout
from vkclouds.scene.camera import Camera, frustum_planes
from vkclouds.scene.layouts import FRAME_DTYPE, displacement_bound, frame_uniforms, srgb_to_linear
from vkclouds.scene.plane import PlaneMesh, build_plane, snap_origin

CLOUD_STAGES = {"vert": "clouds.vert", "tesc": "clouds.tesc", "tese": "clouds.tese", "frag": "clouds.frag"}
FLAT_STAGES = {"vert": "clouds_flat.vert", "frag": "clouds.frag"}
SKY_STAGES = {"vert": "sky.vert", "frag": "sky.frag"}
CORNER_INPUT = dict(vertex_bindings=((0, 8),), vertex_attributes=((0, 0, "VK_FORMAT_R32G32_SFLOAT", 0),))


@dataclass
class Frame:
    """What one recorded frame draws: the uniforms and the visible patch ranges."""

    camera: Camera
    origin: tuple[int, int]
    uniforms: np.ndarray
    ranges: list[tuple[int, int]]  # (first patch, patch count), merged runs of visible chunks
    chunks_visible: int
    clear_rgb: tuple[float, float, float]

    @property
    def patches(self) -> int:
        return sum(n for _, n in self.ranges)


class CloudRenderer:
    """Pipelines, plane mesh, uniforms and descriptors for one render pass / sample count."""

    def __init__(self, ctx, volume, render_pass, samples: int, *, radius: float, chunk: int, wireframe: bool = False):
        self.ctx, self.volume, self.samples = ctx, volume, samples
        self.max_level = float(ctx.limits.maxTessellationGenerationLevel)
        self._objs: list = []
        ctx.adopt(self)
        try:
            self.mesh: PlaneMesh = build_plane(radius, chunk)
            self.vbuf = self._keep(vertex_buffer(ctx, self.mesh.corners, "the cloud-plane patches"))
            self.flat_vbuf = None
            self.ubo = self._keep(uniform_buffer(ctx, FRAME_DTYPE.itemsize, "the frame uniforms"))
            bindings = [
                Binding(0, "uniform_buffer", ("vert", "tesc", "tese", "frag")),
                Binding(1, "sampled_image", ("tese", "frag")),
            ]
            self.layout = self._keep(PipelineLayout(ctx, bindings, 0, (), 1, "the cloud pipelines"))
            self.set = self.layout.allocate_set()
            self.set.write_buffer(0, self.ubo)
            self.set.write_image(1, volume.image, volume.sampler)
            self.render_pass = render_pass
            self.clouds = self._keep(self._clouds_pipeline(wireframe))
            self.sky = self._keep(GraphicsPipeline(
                ctx, SKY_STAGES, render_pass,
                GraphicsState(samples=samples, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL"),
                layout=self.layout, label="the sky pipeline",
            ))
            self.flat = None
        except BaseException:
            self.close()
            raise

    def _keep(self, obj):
        self._objs.append(obj)
        return obj

    def _clouds_pipeline(self, wireframe: bool):
        mode = "VK_POLYGON_MODE_LINE" if wireframe and "fillModeNonSolid" in self.ctx.features else "VK_POLYGON_MODE_FILL"
        state = GraphicsState(patch_control_points=4, samples=self.samples, polygon_mode=mode, **CORNER_INPUT)
        return GraphicsPipeline(self.ctx, CLOUD_STAGES, self.render_pass, state, layout=self.layout, label="the cloud-plane pipeline")

    def ensure_flat(self) -> None:
        """The untessellated baseline pipeline (benchmarks), made on first use."""
        if self.flat is None:
            self.flat_vbuf = self._keep(vertex_buffer(self.ctx, self.mesh.flat_triangles(), "the flat-plane triangles"))
            state = GraphicsState(samples=self.samples, **CORNER_INPUT)
            self.flat = self._keep(GraphicsPipeline(self.ctx, FLAT_STAGES, self.render_pass, state, layout=self.layout, label="the flat-plane pipeline"))

    def prepare(self, cfg, camera: Camera, width: int, height: int) -> Frame:
        """CPU side of a frame: snap, cull chunks, fill and upload the uniforms."""
        c = cfg.clouds
        origin = snap_origin(camera.position[0], camera.position[2])
        u = frame_uniforms(cfg, camera, origin, self.volume.means[0], self.max_level, width, height)
        planes = frustum_planes(camera.view_projection(width / height))
        visible = self.mesh.visible_chunks(planes, origin, c.height, displacement_bound(c))
        ranges: list[list[int]] = []
        for ci in visible:
            first, count = int(self.mesh.chunk_first[ci]), int(self.mesh.chunk_count[ci])
            if ranges and ranges[-1][0] + ranges[-1][1] == first:
                ranges[-1][1] += count
            else:
                ranges.append([first, count])
        self.ubo.write(u)
        fog = tuple(float(x) for x in srgb_to_linear(cfg.fog.color))
        return Frame(camera, origin, u, [tuple(r) for r in ranges], len(visible), fog)

    def record(self, cmd, frame: Frame, flat: bool = False) -> None:
        """Inside a render pass: the plane (tessellated, or the flat baseline), then the sky."""
        if flat:
            self.ensure_flat()
            self.flat.bind(cmd, self.set)
            bind_vertex_buffer(cmd, self.flat_vbuf)
            for first, count in frame.ranges:
                draw(cmd, count * 6, first * 6)
        else:
            self.clouds.bind(cmd, self.set)
            bind_vertex_buffer(cmd, self.vbuf)
            for first, count in frame.ranges:
                draw(cmd, count * 4, first * 4)
        self.sky.bind(cmd, self.set)
        draw(cmd, 3)

    def close(self) -> None:
        while self._objs:
            self._objs.pop().close()
        self.ctx.release(self)


def record_frame(cmd, target, renderer: CloudRenderer, frame: Frame, *, stats=None, flat: bool = False) -> None:
    """Record one whole frame into ``target`` (offscreen or swapchain image): the one draw path."""
    if stats is not None:
        stats.reset(cmd)
    target.begin(cmd, (*frame.clear_rgb, 1.0))
    if stats is not None:
        stats.begin(cmd)
    renderer.record(cmd, frame, flat=flat)
    if stats is not None:
        stats.end(cmd)
    target.end(cmd)
