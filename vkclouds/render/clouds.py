"""The cloud renderer and ``record_frame``, the one draw path of capture, benchmark and viewer.

Per frame the CPU snaps every sea level's origin to the camera (vkclouds/scene/plane.py), culls
the 1 m level's patches against the frustum and the rim fade (chunks first, then patches: on
lavapipe the control shader costs about 2 us a patch even for a patch it culls), sorts them
nearest first, culls the rings' blocks, writes the uniforms and the index list, and records: the
tessellated 1 m level, its far patches as triangles, the rings (one lattice, the level as the
instance), the world objects, then the sky where nothing is and the background clouds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vkclouds.gpu import Binding, GpuObject, GraphicsPipeline, GraphicsState
from vkclouds.gpu.commands import bind_index_buffer, bind_vertex_buffer, draw, draw_indexed
from vkclouds.gpu.memory import index_buffer, uniform_buffer, vertex_buffer, volume_image
from vkclouds.gpu.pipelines import PipelineLayout
from vkclouds.noise.volume import sea_texels
from vkclouds.scene.camera import Camera
from vkclouds.scene.layouts import FRAME_DTYPE, displacement_bound, fogged_test, frame_uniforms, srgb_to_linear
from vkclouds.scene.objects import object_vertices
from vkclouds.scene.plane import (
    PlaneMesh,
    RingMesh,
    batches,
    build_plane,
    build_ring,
    edge_levels,
    patch_indices,
    plane_half,
    ring_variant,
    snap_origin,
    tess_vertex_bound,
)

CLOUD_STAGES = {"vert": "clouds.vert", "tesc": "clouds.tesc", "tese": "clouds.tese", "frag": "clouds.frag"}
FLAT_STAGES = {"vert": "clouds_flat.vert", "frag": "clouds.frag"}
FAR_STAGES = {"vert": "clouds_far.vert", "frag": "clouds.frag"}
RING_STAGES = {"vert": "clouds_ring.vert", "frag": "clouds.frag"}
SKY_STAGES = {"vert": "sky.vert", "frag": "sky.frag"}
OBJECT_STAGES = {"vert": "objects.vert", "frag": "objects.frag"}
BACKGROUND_STAGES = {"vert": "background.vert", "frag": "background.frag"}
OBJECT_INPUT = dict(vertex_bindings=((0, 36),), vertex_attributes=(
    (0, 0, "VK_FORMAT_R32G32B32_SFLOAT", 0), (1, 0, "VK_FORMAT_R32G32B32_SFLOAT", 12), (2, 0, "VK_FORMAT_R32G32B32_SFLOAT", 24)))
# llvmpipe (Mesa 22.3) silently drops tessellated output past 65,536 vertices in one draw
# (16-bit element indices after the tessellator): split the tessellated patches into draws whose
# vertex bound stays under that.
TESS_VERTICES_PER_DRAW = 60000
FAR_MARGIN = 0.9
LAYER_COUNT_ID = 0  # constant_id of LAYER_COUNT in glsl/include/frame.glsl
PIXEL_NOISE_ID = 1  # constant_id of PIXEL_NOISE: the far rings look the first layer up per pixel
FOG_BEYOND_ID = 2  # constant_id of FOG_BEYOND in glsl/objects.frag: the estimate beyond the drawn sea
CORNER_INPUT = dict(vertex_bindings=((0, 8),), vertex_attributes=((0, 0, "VK_FORMAT_R32G32_SFLOAT", 0),))


@dataclass
class Frame:
    """What one recorded frame draws: its resource slot, the uniforms and the visible patches."""

    slot: int
    camera: Camera
    origin: tuple[int, int]
    uniforms: np.ndarray
    near: int  # visible patches that are tessellated, nearest first
    near_draws: list  # (first, count) runs of them, each within TESS_VERTICES_PER_DRAW
    far: int  # visible patches at level 1 everywhere, drawn as displaced triangles
    rings: list  # (first index, index count, level) draws of the rings' visible blocks
    pixel_level: int  # the first ring drawn with the first layer's shading per pixel
    clear_rgb: tuple[float, float, float]
    flat: bool = False  # indices prepared for the flat baseline instead
    background: bool = True  # draw the background clouds (tests turn them off to compare)
    background_count: int = 0  # billboards to draw (from the config, not read back from the uniforms)
    objects_beyond: bool = True  # some object reaches past the rim fade's start: the fog's estimate is needed

    @property
    def patches(self) -> int:
        return self.near + self.far

    @property
    def ring_cells(self) -> int:
        return sum(count for _, count, _ in self.rings) // 6


class _Slot:
    """Per-frame-in-flight resources: uniforms, index lists (tessellated and flat), descriptor set."""

    def __init__(self, renderer, i: int):
        ctx, n = renderer.ctx, renderer.mesh.patches
        self.ubo = renderer.keep(uniform_buffer(ctx, FRAME_DTYPE.itemsize, f"the frame uniforms ({i})"))
        self.indices = renderer.keep(index_buffer(ctx, n, f"the tessellated patches ({i})"))
        self.tri_indices = renderer.keep(index_buffer(ctx, n * 6, f"the far / flat patch triangles ({i})"))
        self.set = renderer.layout.allocate_set()
        self.set.write_buffer(0, self.ubo)
        self.set.write_image(1, renderer.sea_image, renderer.volume.sampler)
        self.visible = np.zeros(0, np.int64)


class CloudRenderer(GpuObject):
    """Pipelines, plane mesh and per-frame slots for one render pass / sample count; it owns all of
    them (GpuObject.keep), the noise volume stays its caller's."""

    def __init__(self, ctx, volume, render_pass, samples: int, *, radius: float, chunk: int,
                 wireframe: bool = False, slots: int = 1, objects=(), layers: int = 2):
        super().__init__(ctx, "the cloud renderer")
        self.volume, self.samples = volume, samples
        self.max_level = float(ctx.limits.maxTessellationGenerationLevel)
        self.spread = volume.spread(0)
        self.clouds = self.far = self.ring_pipe = self.far_ring_pipe = self.sky = self.solid = self.solid_near = self.background = None
        self._by_layers: dict[int, tuple] = {}
        try:
            # the first channel with its tangent and binormal differences, one tap a layer
            texels = sea_texels(volume)
            self.sea_image = self.keep(volume_image(ctx, texels.shape[0], "rgba16f", "the sea's noise and tangent differences"))
            self.sea_image.upload(texels)
            self.mesh: PlaneMesh = build_plane(radius, chunk)
            self.vbuf = self.keep(vertex_buffer(ctx, self.mesh.patch_min, "the cloud-plane patches"))
            self.objects = tuple(objects)
            verts = object_vertices(self.objects)
            self.object_count = len(verts)
            self.object_vbuf = self.keep(vertex_buffer(ctx, verts, "the world objects")) if len(verts) else None
            # each object's centre across and the radius of a circle around it (for the choice of
            # the object pipeline with or without the estimate beyond the drawn sea)
            self.object_reach = np.array([[o.position[0], o.position[2], 0.5 * math.hypot(o.size[0], o.size[2] if o.kind == "box" else o.size[0])]
                                          for o in self.objects], np.float64).reshape(-1, 3)
            self.corner_vbuf = self.keep(vertex_buffer(ctx, self.mesh.lattice, "the cloud-plane corner lattice"))
            self.ring: RingMesh = build_ring(plane_half(radius))
            self.ring_vbuf = self.keep(vertex_buffer(ctx, self.ring.lattice, "the ring lattice"))
            self.ring_ibuf = self.keep(index_buffer(ctx, len(self.ring.indices), "the ring cells"))
            self.ring_ibuf.write(self.ring.indices)
            bindings = [
                Binding(0, "uniform_buffer", ("vert", "tesc", "tese", "frag")),
                Binding(1, "sampled_image", ("vert", "tese", "frag")),
            ]
            self.layout = self.keep(PipelineLayout(ctx, bindings, 0, (), slots, "the cloud pipelines"))
            self.slots = [_Slot(self, i) for i in range(slots)]
            self.render_pass = render_pass
            self.wireframe = wireframe
            self.layer_count = layers
            # pipelines of other layer counts (the count is a specialisation constant, see
            # glsl/include/frame.glsl), kept so the viewer's 5/6 keys switch without a wait
            self.clouds, self.far, self.ring_pipe, self.far_ring_pipe, self.sky, self.solid, self.solid_near, self.background = self._pipelines(wireframe)
            self.flat = None
        except BaseException:
            self.close()
            raise

    def _pipelines(self, wireframe: bool, layers: int | None = None):
        """The cloud-plane (tessellated), far-patch, sky, object and background pipelines, from
        the SPIR-V on disk, specialised for ``layers`` noise layers."""
        ctx, rp, n = self.ctx, self.render_pass, self.samples
        spec = {LAYER_COUNT_ID: int(self.layer_count if layers is None else layers)}
        mode = "VK_POLYGON_MODE_LINE" if wireframe and "fillModeNonSolid" in ctx.features else "VK_POLYGON_MODE_FILL"
        made = []
        try:
            made.append(GraphicsPipeline(ctx, CLOUD_STAGES, rp, GraphicsState(patch_control_points=1, samples=n, polygon_mode=mode, **CORNER_INPUT),
                                         layout=self.layout, spec=spec, label="the cloud-plane pipeline"))
            made.append(GraphicsPipeline(ctx, FAR_STAGES, rp, GraphicsState(samples=n, polygon_mode=mode, **CORNER_INPUT),
                                         layout=self.layout, spec=spec, label="the far cloud-plane pipeline"))
            made.append(GraphicsPipeline(ctx, RING_STAGES, rp, GraphicsState(samples=n, polygon_mode=mode, **CORNER_INPUT),
                                         layout=self.layout, spec=spec, label="the ring pipeline"))
            made.append(GraphicsPipeline(ctx, RING_STAGES, rp, GraphicsState(samples=n, polygon_mode=mode, **CORNER_INPUT),
                                         layout=self.layout, spec={**spec, PIXEL_NOISE_ID: True}, label="the far-ring pipeline"))
            made.append(GraphicsPipeline(ctx, SKY_STAGES, rp, GraphicsState(samples=n, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL"),
                                         layout=self.layout, spec=spec, label="the sky pipeline"))
            objects = GraphicsState(samples=n, polygon_mode=mode, cull_mode="VK_CULL_MODE_NONE", **OBJECT_INPUT)
            made.append(GraphicsPipeline(ctx, OBJECT_STAGES, rp, objects, layout=self.layout, spec=spec, label="the world-object pipeline"))
            made.append(GraphicsPipeline(ctx, OBJECT_STAGES, rp, objects, layout=self.layout, spec={**spec, FOG_BEYOND_ID: False},
                                         label="the near world-object pipeline"))
            made.append(GraphicsPipeline(ctx, BACKGROUND_STAGES, rp,
                                         GraphicsState(samples=n, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL", blend=True),
                                         layout=self.layout, spec=spec, label="the background-cloud pipeline"))
        except BaseException:
            for p in made:
                p.close()
            raise
        return tuple(self.keep(p) for p in made)

    def _current(self) -> tuple:
        return (self.clouds, self.far, self.ring_pipe, self.far_ring_pipe, self.sky, self.solid, self.solid_near, self.background)

    def _drop_cached(self) -> None:
        cached = getattr(self, "_by_layers", {})
        while cached:
            for p in cached.popitem()[1]:
                p.close()

    def _swap(self, new) -> None:
        """Install ``new`` for the current layer count; every other pipeline set is dropped (they
        were built with the old shaders or fill mode)."""
        old = self._current()
        self.clouds, self.far, self.ring_pipe, self.far_ring_pipe, self.sky, self.solid, self.solid_near, self.background = new
        for p in old:
            p.close()
        self._drop_cached()

    def set_layers(self, layers: int) -> None:
        """Switch to pipelines specialised for ``layers`` noise layers, built on first use and kept
        (a pipeline still used by a frame in flight is never destroyed here)."""
        layers = int(layers)
        if layers == self.layer_count:
            return
        new = self._by_layers.pop(layers, None) or self._pipelines(self.wireframe, layers)
        self._by_layers[self.layer_count] = self._current()
        self.clouds, self.far, self.ring_pipe, self.far_ring_pipe, self.sky, self.solid, self.solid_near, self.background = new
        self.layer_count = layers

    def set_wireframe(self, on: bool) -> None:
        """Wireframe (fillModeNonSolid) or filled; the caller makes sure the GPU is idle."""
        if on != self.wireframe:
            self._swap(self._pipelines(on))
            self.wireframe = on

    def reload(self) -> None:
        """Rebuild the pipelines from spirv/ (after tools/compile_shaders.py); on any error the old
        ones stay and the error propagates. The caller makes sure the GPU is idle."""
        self._swap(self._pipelines(self.wireframe))
        if self.flat is not None:
            old = self.flat
            self.flat = self.keep(self._flat_pipeline())
            old.close()

    def ensure_flat(self) -> None:
        """The untessellated baseline pipeline (benchmarks), made on first use."""
        if self.flat is None:
            self.flat = self.keep(self._flat_pipeline())

    def _flat_pipeline(self):
        state = GraphicsState(samples=self.samples, **CORNER_INPUT)
        return GraphicsPipeline(self.ctx, FLAT_STAGES, self.render_pass, state, layout=self.layout, label="the flat-plane pipeline")

    def prepare(self, cfg, camera: Camera, width: int, height: int, slot: int = 0, flat: bool = False,
                origin: tuple[int, int] | None = None) -> Frame:
        """CPU side of a frame: snap the levels' origins, cull patches (nearest first) and ring
        blocks, upload the uniforms and the index list into ``slot`` (which the GPU must be done
        with)."""
        c = cfg.clouds
        s = self.slots[slot]
        self.set_layers(len(c.layers))
        if origin is None:  # tests force another origin to show that it does not change the picture
            origin = snap_origin(camera.position[0], camera.position[2])
        u = frame_uniforms(cfg, camera, origin, self.volume.means[0], self.max_level, width, height, self.spread)
        planes = u["frustum"].astype(np.float64)  # frustum_planes of this frame's view-projection
        bound = displacement_bound(c, self.spread)
        fade_end = c.fade_end * c.far_radius
        visible = self.mesh.visible_patches(planes, origin, c.height, bound, eye=camera.position, fade_end=fade_end)
        rings = []
        if not flat:
            levels = u["rings"][: int(u["level_count"])]
            todo = [(level, ring_variant(levels[level, :2], levels[level - 1, :2], float(levels[level, 2])), levels[level, :2],
                     float(levels[level, 2])) for level in range(1, len(levels))]
            rings = self.ring.draws(todo, planes, c.height, bound, camera.position, fade_end, fogged_test(cfg, camera.position))
        s.ubo.write(u)
        levels = edge_levels(self.mesh.patch_min[visible], origin, c.height, camera.position, camera.focal_px(height), c.edge_px)
        if flat:
            self.ensure_flat()
            far = np.ones(len(visible), bool)
        else:
            # level 1 on every edge, with a margin so the GPU's rounding clamps it to exactly 1 too
            far = levels.max(axis=1) < FAR_MARGIN
        near_idx, far_idx = visible[~far], visible[far]
        draws = batches(tess_vertex_bound(levels[~far], min(c.max_level, self.max_level)), TESS_VERTICES_PER_DRAW)
        if len(near_idx):
            s.indices.write(patch_indices(near_idx))
        if len(far_idx):
            s.tri_indices.write(patch_indices(far_idx, self.mesh))
        fog = tuple(float(x) for x in srgb_to_linear(cfg.fog.color))
        bg = cfg.background.count if cfg.background.enabled else 0
        reach = self.object_reach
        beyond = bool(len(reach)) and bool(np.any(np.hypot(reach[:, 0] - camera.position[0], reach[:, 1] - camera.position[2]) + reach[:, 2]
                                                  >= c.fade_start * c.far_radius))
        return Frame(slot, camera, origin, u, len(near_idx), draws, len(far_idx), rings, int(u["pixel_level"]),
                     fog, flat, background_count=bg, objects_beyond=beyond)

    def record(self, cmd, frame: Frame) -> None:
        """Inside a render pass: the tessellated patches, the far patches (or, for a frame prepared
        with ``flat=True``, the flat baseline instead of both), then the sky where nothing is."""
        s = self.slots[frame.slot]
        if frame.near:
            self.clouds.bind(cmd, s.set)
            bind_vertex_buffer(cmd, self.vbuf)
            bind_index_buffer(cmd, s.indices)
            for first, count in frame.near_draws:
                draw_indexed(cmd, count, first)
        if frame.far:
            (self.flat if frame.flat else self.far).bind(cmd, s.set)
            bind_vertex_buffer(cmd, self.corner_vbuf)
            bind_index_buffer(cmd, s.tri_indices)
            draw_indexed(cmd, frame.far * 6)
        if frame.rings:
            bind_vertex_buffer(cmd, self.ring_vbuf)
            bind_index_buffer(cmd, self.ring_ibuf)
            bound = None
            for first, count, level in frame.rings:
                pipe = self.far_ring_pipe if level >= frame.pixel_level else self.ring_pipe
                if pipe is not bound:
                    pipe.bind(cmd, s.set)
                    bound = pipe
                draw_indexed(cmd, count, first, instance=level)
        if self.object_vbuf is not None:
            (self.solid if frame.objects_beyond else self.solid_near).bind(cmd, s.set)
            bind_vertex_buffer(cmd, self.object_vbuf)
            draw(cmd, self.object_count)
        self.sky.bind(cmd, s.set)
        draw(cmd, 3)
        count = frame.background_count if frame.background else 0
        if count:
            # after the sky: blended over it, depth-tested against the world, never in front of it
            self.background.bind(cmd, s.set)
            draw(cmd, 6 * count)

    def _before_close(self) -> None:
        self.clouds = self.far = self.ring_pipe = self.far_ring_pipe = self.sky = self.solid = self.solid_near = self.background = None
        self._by_layers = {}


def record_frame(cmd, target, renderer: CloudRenderer, frame: Frame, *, stats=None) -> None:
    """Record one whole frame into ``target`` (offscreen or swapchain image): the one draw path."""
    if stats is not None:
        stats.reset(cmd)
    target.begin(cmd, (*frame.clear_rgb, 1.0))
    if stats is not None:
        stats.begin(cmd)
    renderer.record(cmd, frame)
    if stats is not None:
        stats.end(cmd)
    target.end(cmd)
