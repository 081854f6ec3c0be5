"""The cloud renderer and ``record_frame``, the one draw path of capture, benchmark and viewer.

A frame is GPU-driven: the CPU fills the slot's uniforms (the levels' snapped origins, the
camera, the config) and submits. The command buffer runs the culling pass first (glsl/cull.comp:
every 1 m patch and ring block against the frustum, the rim fade and the fog, the tessellated or
far path per patch, written as indirect draws and their counts), then the render pass draws from
those commands: the tessellated 1 m level, its far patches as triangles, the rings (one lattice,
the level as the instance), the world objects, then the sky where nothing is and the background
clouds. What a command buffer records depends only on the slot, the pipelines and a few settings
(``CloudRenderer.record_key``), so callers record it once and resubmit it while the key holds.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vkclouds.colour import srgb_to_linear
from vkclouds.gpu import ComputePipeline, GpuObject, GraphicsPipeline, GraphicsState
from vkclouds.gpu.commands import (
    INDIRECT_STRIDE,
    bind_index_buffer,
    bind_vertex_buffer,
    compute_to_draw_barrier,
    draw,
    draw_indexed_indirect,
    draw_indexed_indirect_count,
)
from vkclouds.gpu.memory import compute_image, culled_buffer, index_buffer, storage_input, uniform_buffer, vertex_buffer, volume_image
from vkclouds.gpu.pipelines import PipelineLayout, reflected_bindings
from vkclouds.gpu.selection import draw_path_for
from vkclouds.gpu.shaders import load_spirv
from vkclouds.scene.camera import Camera
from vkclouds.scene.contracts import (
    AOV,
    COUNTS,
    CULL_GROUP,
    CULL_PUSH,
    FLAT,
    FOG_BEYOND,
    KEEP_ALL,
    LAYER_COUNT,
    PARALLAX,
    SEA_SLICES,
    SLICE_GROUP,
)
from vkclouds.scene.layouts import FRAME_DTYPE, MAX_LEVELS, frame_uniforms
from vkclouds.scene.objects import object_vertices
from vkclouds.scene.plane import PlaneMesh, RingMesh, block_table, build_plane, build_ring, patch_table, plane_half, snap_origin
from vkclouds.worley.volume import sea_texels

CLOUD_STAGES = {"vert": "clouds.vert", "tesc": "clouds.tesc", "tese": "clouds.tese", "frag": "clouds.frag"}
FLAT_STAGES = {"vert": "clouds_flat.vert", "frag": "clouds.frag"}
FAR_STAGES = {"vert": "clouds_far.vert", "frag": "clouds.frag"}
RING_STAGES = {"vert": "clouds_ring.vert", "frag": "clouds.frag"}
SKY_STAGES = {"vert": "sky.vert", "frag": "sky.frag"}
OBJECT_STAGES = {"vert": "objects.vert", "frag": "objects.frag"}
BACKGROUND_STAGES = {"vert": "background.vert", "frag": "background.frag"}
ALL_STAGES = (CLOUD_STAGES, FLAT_STAGES, FAR_STAGES, RING_STAGES, SKY_STAGES, OBJECT_STAGES, BACKGROUND_STAGES)


def _code_of(stages: dict[str, str], code: dict[str, bytes]) -> dict[str, bytes]:
    return {stage: code[name] for stage, name in stages.items()}


def load_stage_code() -> dict[str, bytes]:
    """The SPIR-V of every graphics stage the renderer uses, read once: pipelines built later
    (another layer count, a culling side) use the same code as those built with it, whatever
    spirv/ holds by then (a reload reads it again)."""
    return {name: load_spirv(name) for stages in ALL_STAGES for name in stages.values()}


OBJECT_INPUT = dict(
    vertex_bindings=((0, 36),),
    vertex_attributes=((0, 0, "VK_FORMAT_R32G32B32_SFLOAT", 0), (1, 0, "VK_FORMAT_R32G32B32_SFLOAT", 12), (2, 0, "VK_FORMAT_R32G32B32_SFLOAT", 24)),
)
# llvmpipe (Mesa 22.3) silently drops tessellated output past 65,536 vertices in one draw
# (16-bit element indices after the tessellator): split the tessellated patches into draws whose
# vertex bound stays under that.
TESS_VERTICES_PER_DRAW = 60000
CORNER_INPUT = dict(vertex_bindings=((0, 8),), vertex_attributes=((0, 0, "VK_FORMAT_R32G32_SFLOAT", 0),))


CULL_SHADER = "cull.comp"
SLICE_SHADER = "sea_slice.comp"  # the layers' and the coverage's planes of the noise, every frame
COUNTS_BYTES = 4 * COUNTS.value  # the Draws buffer's counts, before its commands


@dataclass
class Frame:
    """What one frame draws: its resource slot, the uniforms, and the settings its recorded
    commands depend on. What the culling pass chose is known once the GPU is done with the frame
    (``near``, ``far``, ``rings``: read back from the slot until it is reused)."""

    slot: int
    camera: Camera
    origin: tuple[int, int]
    uniforms: np.ndarray
    level_count: int  # sea levels, the 1 m plane included
    clear_rgb: tuple[float, float, float]
    flat: bool = False  # the flat baseline instead of the sea (benchmarks)
    keep_all: bool = False  # no culling: every patch and ring block drawn (tests compare)
    background: bool = True  # draw the background clouds (tests turn them off to compare)
    background_count: int = 0  # billboards to draw (from the config, not read back from the uniforms)
    objects_beyond: bool = True  # some object reaches past the rim fade's start: the fog's estimate is needed
    faces: str | None = None  # the sea's faces culled (a VkCullModeFlagBits name; None: none), see sea_faces
    renderer: object = None

    def culled(self, lists: bool = True) -> Culled:
        """``lists=False``: the counts and draws only (the host-visible Draws buffer), without
        the copy of the device-local index lists."""
        return self.renderer.culled(self.slot, lists)

    @property
    def near(self) -> int:
        return self.culled(False).near

    @property
    def far(self) -> int:
        return self.culled(False).far

    @property
    def rings(self) -> list:
        return self.culled(False).rings

    @property
    def ring_cells(self) -> int:
        return sum(count for _, count, _ in self.rings) // 6


@dataclass
class Culled:
    """What the culling pass wrote for a slot, read back (tests, benchmark)."""

    near: int  # tessellated patches
    near_draws: list  # (first, count) of each tessellated draw
    near_ids: np.ndarray  # their control points, in draw order
    far: int  # patches drawn as two triangles
    far_corners: np.ndarray  # (far, 6) their lattice indices
    rings: list  # (first index, index count, level) of each ring draw


class _Slot:
    """Per-frame-in-flight resources: uniforms, the culling pass's outputs (indirect commands and
    counts, index lists), and the descriptor sets of the draws and of the culling pass."""

    def __init__(self, renderer, i: int):
        ctx, n = renderer.ctx, renderer.mesh.patches
        self.ubo = renderer.keep(uniform_buffer(ctx, FRAME_DTYPE.itemsize, f"the frame uniforms ({i})"))
        self.draws = renderer.keep(
            culled_buffer(ctx, COUNTS_BYTES + INDIRECT_STRIDE * renderer.command_slots, "indirect", f"the indirect draws ({i})")
        )
        # the tessellated patches' control points, then the far patches' triangles
        # (and the culling pass's per-patch scratch: 8 uints a patch in all)
        self.indices = renderer.keep(culled_buffer(ctx, 4 * 8 * n, "index", f"the culled index lists ({i})"))
        n = renderer.sea_image.extent
        self.slice = renderer.keep(
            compute_image(ctx, n[0], n[2], "VK_FORMAT_R16G16B16A16_SFLOAT", f"the sea's noise planes ({i})", layers=SEA_SLICES.value)
        )
        self.heights = renderer.keep(
            compute_image(ctx, n[0], n[2], "VK_FORMAT_R16_SFLOAT", f"the sea's height planes ({i})", layers=SEA_SLICES.value)
        )
        self.set = renderer.layout.allocate_set()
        self.set.write_buffer(0, self.ubo)
        self.set.write_image(1, renderer.sea_image, renderer.volume.sampler)
        self.set.write_image(2, self.slice, renderer.volume.sampler, layout="VK_IMAGE_LAYOUT_GENERAL")
        self.set.write_image(3, self.heights, renderer.volume.sampler, layout="VK_IMAGE_LAYOUT_GENERAL")
        self.slice_set = renderer.slice_pass.layout.allocate_set()
        self.slice_set.write_buffer(0, self.ubo)
        self.slice_set.write_image(1, renderer.sea_image, renderer.volume.sampler)
        self.slice_set.write_image(2, self.slice)
        self.slice_set.write_image(3, self.heights)
        self.cull_set = renderer.cull.layout.allocate_set()
        self.cull_set.write_buffer(0, self.ubo)
        self.cull_set.write_image(1, renderer.sea_image, renderer.volume.sampler)  # (frame.glsl declares it: the layout is reflected)
        self.cull_set.write_buffer(2, renderer.patch_buf)
        self.cull_set.write_buffer(3, renderer.block_buf)
        self.cull_set.write_buffer(4, self.draws)
        self.cull_set.write_buffer(5, self.indices)


def sea_faces(eye_y: float, plane_height: float, bound: float, mirrored: bool) -> str | None:
    """The sea's faces that no view ray from the eye can meet first, to be culled: from above
    every point the displacement can reach (``bound`` m either side of the plane), a ray meets
    the surface's top side first, so the other side's faces go (and from below, the top side's).
    The top side is the back face in the pipelines' winding (glsl/clouds.frag lights a front
    face as the underside), the other way round where the camera's axes are mirrored. Between
    the two, inside the layer, nothing is culled. It halves the sea's triangles from above on
    grazing views; the surface is a height field (glsl/include/sea.glsl), so no face it drops
    could have shown (the tessellated patches are culled too, their winding the same)."""
    if abs(eye_y - plane_height) <= bound:
        return None
    above = eye_y > plane_height
    return "VK_CULL_MODE_FRONT_BIT" if above != mirrored else "VK_CULL_MODE_BACK_BIT"


@functools.lru_cache(maxsize=8)
def _clear_rgb(srgb: tuple) -> tuple:
    """The clear colour for a fog colour (linear; part of the record key)."""
    return tuple(float(x) for x in srgb_to_linear(srgb))


class CloudRenderer(GpuObject):
    """Pipelines, plane mesh and per-frame slots for one render pass / sample count; it owns all of
    them (GpuObject.keep), the noise volume stays its caller's."""

    def __init__(
        self,
        ctx,
        volume,
        render_pass,
        samples: int,
        *,
        radius: float,
        wireframe: bool = False,
        slots: int = 1,
        objects=(),
        layers: int = 2,
        draw_path: str | None = None,
        face_culling: bool = True,
        aov: int = 0,
    ):
        """``draw_path``: force "count", "multi" or "single" (vkclouds.gpu.context.DRAW_PATHS;
        by default the best the device has). ``face_culling``: cull the sea's faces no ray can
        meet first (sea_faces; tests turn it off to compare). ``aov``: pipelines that write one
        of AOVS instead of the beauty (into a float target)."""
        path = draw_path or draw_path_for(ctx.features)
        if path not in ("count", "multi", "single"):
            raise ValueError(f"unknown draw path {draw_path!r}")
        if (path == "count" and "drawIndirectCount" not in ctx.features) or (path == "multi" and "multiDrawIndirect" not in ctx.features):
            raise ValueError(f"{ctx.device_name} cannot take the {path!r} draw path")
        super().__init__(ctx, "the cloud renderer")
        self.draw_path = path
        self.aov = int(aov)
        self.volume, self.samples = volume, samples
        self.max_level = float(ctx.limits.maxTessellationGenerationLevel)
        self.spread = volume.spread(0)
        self.generation = 0  # counts pipeline changes: recorded command buffers of an older one are stale
        self.clouds = self.far = self.ring_pipe = self.sky = self.solid = self.solid_near = self.background = None
        self.cull = self.slice_pass = None
        self._by_layers: dict[int, tuple] = {}
        self.face_culling = face_culling
        self._culled: dict[
            tuple[int, str], tuple
        ] = {}  # (layers, cull mode) -> the far-patch and ring pipelines culling those faces, built on first use
        try:
            # the first channel with its tangent and binormal differences, one tap a layer
            texels = sea_texels(volume)
            self.sea_image = self.keep(volume_image(ctx, texels.shape[0], "rgba16f", "the sea's noise and tangent differences"))
            self.sea_image.upload(texels)
            self.mesh: PlaneMesh = build_plane(radius)
            self.vbuf = self.keep(vertex_buffer(ctx, self.mesh.patch_min, "the cloud-plane patches"))
            self.objects = tuple(objects)
            verts = object_vertices(self.objects)
            self.object_count = len(verts)
            self.object_vbuf = self.keep(vertex_buffer(ctx, verts, "the world objects")) if len(verts) else None
            # each object's centre across and the radius of a circle around it (for the choice of
            # the object pipeline with or without the estimate beyond the drawn sea)
            self.object_reach = np.array(
                [[o.position[0], o.position[2], 0.5 * math.hypot(o.size[0], o.size[2] if o.kind == "box" else o.size[0])] for o in self.objects],
                np.float64,
            ).reshape(-1, 3)
            self.corner_vbuf = self.keep(vertex_buffer(ctx, self.mesh.lattice, "the cloud-plane corner lattice"))
            self.ring: RingMesh = build_ring(plane_half(radius))
            self.ring_vbuf = self.keep(vertex_buffer(ctx, self.ring.lattice, "the ring lattice"))
            self.ring_ibuf = self.keep(index_buffer(ctx, len(self.ring.indices), "the ring cells"))
            self.ring_ibuf.write(self.ring.indices)
            # every cloud pipeline's descriptors, as their shaders declare them
            self._code = load_stage_code()
            self.layout = self.keep(PipelineLayout(ctx, reflected_bindings(self._code), 0, (), slots, "the cloud pipelines"))
            # the culling pass: its static tables, its draw-slot regions, its pipeline
            self.patch_buf = self.keep(storage_input(ctx, patch_table(self.mesh), "the culling pass's patches"))
            blocks, self.block_max = block_table(self.ring)
            self.block_buf = self.keep(storage_input(ctx, blocks, "the culling pass's ring blocks"))
            top = 2 * math.ceil((self.max_level - 1) / 2) + 1  # the largest patch: fractional-odd level, + 2 points a side
            largest = (top + 2) ** 2
            self.budget = TESS_VERTICES_PER_DRAW - largest
            self.near_max = math.ceil(self.mesh.patches * largest / self.budget) + 1
            self.ring_max = (MAX_LEVELS - 1) * self.block_max
            self.command_slots = self.near_max + 1 + 2 * self.ring_max
            cull_code = load_spirv(CULL_SHADER)
            self.cull = self.keep(
                ComputePipeline(
                    ctx,
                    cull_code,
                    reflected_bindings({CULL_SHADER: cull_code}),
                    push_size=CULL_PUSH.dtype.itemsize,
                    max_sets=slots,
                    spec={CULL_GROUP.id: 32 if ctx.is_cpu else 256},
                    label="the culling pass",
                )
            )
            slice_code = load_spirv(SLICE_SHADER)
            self.slice_pass = self.keep(
                ComputePipeline(
                    ctx,
                    slice_code,
                    reflected_bindings({SLICE_SHADER: slice_code}),
                    max_sets=slots,
                    label="the noise-plane pass",
                )
            )
            self.slots = [_Slot(self, i) for i in range(slots)]
            self.render_pass = render_pass
            self.wireframe = wireframe
            self.layer_count = layers
            # pipelines of other layer counts (the count is a specialisation constant, see
            # glsl/include/frame.glsl), kept so the viewer's 5/6 keys switch without a wait
            self.clouds, self.far, self.ring_pipe, self.sky, self.solid, self.solid_near, self.background = self._pipelines(wireframe)
            self.flat = None
        except BaseException:
            self.close()
            raise

    def _sea_pipelines(self, wireframe: bool, layers: int | None = None, faces: str | None = None, code: dict | None = None) -> list:
        """The sea's pipelines for ``layers`` noise layers: the tessellated 1 m patches, far
        patches and rings, culling ``faces`` (sea_faces; None: none); the caller keeps them."""
        ctx, rp, n = self.ctx, self.render_pass, self.samples
        spec = {LAYER_COUNT.id: int(self.layer_count if layers is None else layers), AOV.id: self.aov}
        mode = "VK_POLYGON_MODE_LINE" if wireframe and "fillModeNonSolid" in ctx.features else "VK_POLYGON_MODE_FILL"
        state = {"samples": n, "polygon_mode": mode, "cull_mode": faces or "VK_CULL_MODE_NONE", **CORNER_INPUT}
        code = code or self._code
        CLOUD, FAR, RING = (_code_of(st, code) for st in (CLOUD_STAGES, FAR_STAGES, RING_STAGES))
        made = []
        try:
            made.append(
                GraphicsPipeline(
                    ctx, CLOUD, rp, GraphicsState(patch_control_points=1, **state), layout=self.layout, spec=spec, label="the cloud-plane pipeline"
                )
            )
            made.append(
                GraphicsPipeline(
                    ctx, FAR, rp, GraphicsState(**state), layout=self.layout, spec={**spec, PARALLAX.id: True}, label="the far cloud-plane pipeline"
                )
            )
            made.append(
                GraphicsPipeline(
                    ctx, RING, rp, GraphicsState(**state), layout=self.layout, spec={**spec, PARALLAX.id: True}, label="the ring pipeline"
                )
            )
        except BaseException:
            for p in made:
                p.close()
            raise
        return made

    def _pipelines(self, wireframe: bool, layers: int | None = None, code: dict | None = None):
        """The sea's pipelines without face culling (_sea_pipelines), then the sky, object and
        background pipelines, from ``code`` (the renderer's SPIR-V, load_stage_code),
        specialised for ``layers`` noise layers."""
        ctx, rp, n = self.ctx, self.render_pass, self.samples
        code = code or self._code
        spec = {LAYER_COUNT.id: int(self.layer_count if layers is None else layers), AOV.id: self.aov}
        mode = "VK_POLYGON_MODE_LINE" if wireframe and "fillModeNonSolid" in ctx.features else "VK_POLYGON_MODE_FILL"
        SKY, OBJECT, BACKGROUND = (_code_of(st, code) for st in (SKY_STAGES, OBJECT_STAGES, BACKGROUND_STAGES))
        made = self._sea_pipelines(wireframe, layers, code=code)
        try:
            made.append(
                GraphicsPipeline(
                    ctx,
                    SKY,
                    rp,
                    GraphicsState(samples=n, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL"),
                    layout=self.layout,
                    spec=spec,
                    label="the sky pipeline",
                )
            )
            objects = GraphicsState(samples=n, polygon_mode=mode, cull_mode="VK_CULL_MODE_NONE", **OBJECT_INPUT)
            made.append(GraphicsPipeline(ctx, OBJECT, rp, objects, layout=self.layout, spec=spec, label="the world-object pipeline"))
            made.append(
                GraphicsPipeline(
                    ctx, OBJECT, rp, objects, layout=self.layout, spec={**spec, FOG_BEYOND.id: False}, label="the near world-object pipeline"
                )
            )
            made.append(
                GraphicsPipeline(
                    ctx,
                    BACKGROUND,
                    rp,
                    GraphicsState(samples=n, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL", blend=True),
                    layout=self.layout,
                    spec=spec,
                    label="the background-cloud pipeline",
                )
            )
        except BaseException:
            for p in made:
                p.close()
            raise
        return tuple(self.keep(p) for p in made)

    def _current(self) -> tuple:
        return (self.clouds, self.far, self.ring_pipe, self.sky, self.solid, self.solid_near, self.background)

    def _drop_cached(self) -> None:
        for cached in (getattr(self, "_by_layers", {}), getattr(self, "_culled", {})):
            while cached:
                for p in cached.popitem()[1]:
                    p.close()

    def sea(self, frame: Frame) -> tuple:
        """The sea's three pipelines for ``frame`` (tessellated, far patches, rings) culling its
        faces (sea_faces), built on first use and kept for this layer count, fill mode and
        shaders, or the unculled ones."""
        if frame.faces is None:
            return self.clouds, self.far, self.ring_pipe
        key = (self.layer_count, frame.faces)
        if key not in self._culled:
            self._culled[key] = tuple(self.keep(p) for p in self._sea_pipelines(self.wireframe, self.layer_count, frame.faces))
        return self._culled[key]

    def _swap(self, new) -> None:
        """Install ``new`` for the current layer count; every other pipeline set is dropped (they
        were built with the old shaders or fill mode)."""
        old = self._current()
        self.clouds, self.far, self.ring_pipe, self.sky, self.solid, self.solid_near, self.background = new
        self.generation += 1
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
        self.clouds, self.far, self.ring_pipe, self.sky, self.solid, self.solid_near, self.background = new
        self.layer_count = layers
        self.generation += 1

    def set_wireframe(self, on: bool) -> None:
        """Wireframe (fillModeNonSolid) or filled; the caller makes sure the GPU is idle."""
        if on != self.wireframe:
            self._swap(self._pipelines(on))
            self.wireframe = on

    def reload(self) -> None:
        """Rebuild the pipelines from spirv/ (after tools/compile_shaders.py); on any error the old
        ones stay and the error propagates. The caller makes sure the GPU is idle."""
        code = load_stage_code()
        self._swap(self._pipelines(self.wireframe, code=code))
        self._code = code
        if self.flat is not None:
            old = self.flat
            self.flat = self.keep(self._flat_pipeline())
            self.generation += 1
            old.close()

    def ensure_flat(self) -> None:
        """The untessellated baseline pipeline (benchmarks), made on first use."""
        if self.flat is None:
            self.flat = self.keep(self._flat_pipeline())
            self.generation += 1

    def _flat_pipeline(self):
        state = GraphicsState(samples=self.samples, **CORNER_INPUT)
        return GraphicsPipeline(
            self.ctx, _code_of(FLAT_STAGES, self._code), self.render_pass, state, layout=self.layout, label="the flat-plane pipeline"
        )

    def prepare(
        self,
        cfg,
        camera: Camera,
        width: int,
        height: int,
        slot: int = 0,
        flat: bool = False,
        origin: tuple[int, int] | None = None,
        keep_all: bool = False,
    ) -> Frame:
        """CPU side of a frame: the uniforms into ``slot`` (which the GPU must be done with); the
        culling and LOD are the GPU's (record_cull). ``keep_all`` turns culling off."""
        c = cfg.clouds
        self.set_layers(len(c.layers))
        if flat:
            self.ensure_flat()
        if origin is None:  # tests force another origin to show that it does not change the picture
            origin = snap_origin(camera.position[0], camera.position[2])
        u = frame_uniforms(cfg, camera, origin, self.volume.means[0], self.max_level, width, height, self.spread)
        self.slots[slot].ubo.write(u)
        fog = _clear_rgb(tuple(cfg.fog.color))
        bg = cfg.background.count if cfg.background.enabled else 0
        reach = self.object_reach
        beyond = bool(len(reach)) and bool(
            np.any(np.hypot(reach[:, 0] - camera.position[0], reach[:, 1] - camera.position[2]) + reach[:, 2] >= c.fade_start * c.far_radius)
        )
        faces = (
            sea_faces(camera.position[1], c.height, float(u["displacement_bound"]), bool(u["mirrored"] > 0.5))
            if self.face_culling and not flat
            else None
        )
        return Frame(
            slot,
            camera,
            origin,
            u,
            int(u["level_count"]),
            fog,
            flat,
            keep_all,
            background_count=bg,
            objects_beyond=beyond,
            faces=faces,
            renderer=self,
        )

    def record_key(self, frame: Frame) -> tuple:
        """Everything the commands recorded for ``frame`` depend on: while it holds, a command
        buffer recorded for an earlier frame draws this one (only the uniforms differ)."""
        return (
            self.generation,
            frame.slot,
            frame.level_count,
            frame.clear_rgb,
            frame.flat,
            frame.keep_all,
            frame.background_count if frame.background else 0,
            frame.objects_beyond,
            frame.faces,
        )

    def record_cull(self, cmd, frame: Frame) -> None:
        """Outside a render pass: the culling pass into the slot's draws and index lists."""
        s = self.slots[frame.slot]
        flags = (FLAT.value if frame.flat else 0) | (KEEP_ALL.value if frame.keep_all else 0)
        push = np.array((self.mesh.patches, flags, self.near_max, self.ring_max, self.budget, self.block_max), CULL_PUSH.dtype).tobytes()
        self.cull.dispatch(cmd, (1, 1, 1), s.cull_set, push=push)
        w, _, d = self.sea_image.extent  # every draw of the sea (the flat baseline too) samples the planes
        self.slice_pass.dispatch(cmd, (-(-w // SLICE_GROUP.value), -(-d // SLICE_GROUP.value), SEA_SLICES.value), s.slice_set)
        compute_to_draw_barrier(cmd)

    def _indirect(self, cmd, s: _Slot, region: int, count_index: int, slots: int) -> None:
        """The draws of one command region: as many as the culling pass counted, or every slot."""
        if slots <= 0:
            return
        offset = COUNTS_BYTES + INDIRECT_STRIDE * region
        limit = int(self.ctx.limits.maxDrawIndirectCount)  # 1 without multiDrawIndirect, >= 65,535 with it
        if self.draw_path == "count":
            # (a region holds at most one run of blocks in two, far below the limit of any device)
            draw_indexed_indirect_count(cmd, s.draws, offset, s.draws, 4 * count_index, min(slots, limit))
        elif self.draw_path == "multi":
            for first in range(0, slots, limit):
                draw_indexed_indirect(cmd, s.draws, offset + INDIRECT_STRIDE * first, min(limit, slots - first))
        else:
            for i in range(slots):
                draw_indexed_indirect(cmd, s.draws, offset + INDIRECT_STRIDE * i, 1)

    def record(self, cmd, frame: Frame) -> None:
        """Inside a render pass: the objects (first, so the depth test spares the sea's dear
        fragments behind them), the tessellated patches, the far patches (or, for a frame prepared
        with ``flat=True``, the flat baseline instead of both), the rings, then the sky where
        nothing is and the background clouds."""
        s = self.slots[frame.slot]
        clouds, far, ring_pipe = self.sea(frame)
        if self.object_vbuf is not None:
            (self.solid if frame.objects_beyond else self.solid_near).bind(cmd, s.set)
            bind_vertex_buffer(cmd, self.object_vbuf)
            draw(cmd, self.object_count)
        if not frame.flat:
            clouds.bind(cmd, s.set)
            bind_vertex_buffer(cmd, self.vbuf)
            bind_index_buffer(cmd, s.indices)
            self._indirect(cmd, s, 0, 0, self.near_max)
        (self.flat if frame.flat else far).bind(cmd, s.set)
        bind_vertex_buffer(cmd, self.corner_vbuf)
        bind_index_buffer(cmd, s.indices)
        self._indirect(cmd, s, self.near_max, 1, 1)
        levels = 1 if frame.flat else frame.level_count
        if levels > 1:  # (every ring in the culling pass's first ring region: glsl/cull.comp)
            bind_vertex_buffer(cmd, self.ring_vbuf)
            bind_index_buffer(cmd, self.ring_ibuf)
            ring_pipe.bind(cmd, s.set)
            self._indirect(cmd, s, self.near_max + 1, 2, (levels - 1) * self.block_max)
        self.sky.bind(cmd, s.set)
        draw(cmd, 3)
        count = frame.background_count if frame.background else 0
        if count:
            # after the sky: blended over it, depth-tested against the world, never in front of it
            self.background.bind(cmd, s.set)
            draw(cmd, 6 * count)

    def culled(self, slot: int = 0, lists: bool = True) -> Culled:
        """What the culling pass wrote into ``slot`` (after the GPU is done with its frame);
        ``lists=False`` leaves the index lists out (empty arrays) and reads no device memory."""
        s = self.slots[slot]
        raw = s.draws.read(np.uint32)
        counts, cmds = raw[: COUNTS.value], raw[COUNTS.value :].reshape(-1, 5)
        n = self.mesh.patches
        near_cmds = cmds[: counts[0]]
        near_draws = [(int(c[2]), int(c[0])) for c in near_cmds if c[0]]
        near = int(near_cmds[:, 0].sum())
        far = int(cmds[self.near_max, 0]) // 6 if counts[1] else 0
        rings = []
        for region, count in ((self.near_max + 1, counts[2]), (self.near_max + 1 + self.ring_max, counts[3])):
            rings += [(int(c[2]), int(c[0]), int(c[4])) for c in cmds[region : region + count]]
        if not lists:
            return Culled(near, near_draws, np.zeros(0, np.uint32), far, np.zeros((0, 6), np.uint32), rings)
        idx = s.indices.readback(np.uint32)
        return Culled(near, near_draws, idx[:near].copy(), far, idx[n : n + 6 * far].reshape(-1, 6).copy(), rings)

    def _before_close(self) -> None:
        self.clouds = self.far = self.ring_pipe = self.sky = self.solid = self.solid_near = self.background = None
        self._by_layers = {}
        self._culled = {}


def record_frame(cmd, target, renderer: CloudRenderer, frame: Frame, *, stats=None) -> None:
    """Record one whole frame into ``target`` (offscreen or swapchain image): the one draw path.
    The culling pass runs first, outside the render pass."""
    renderer.record_cull(cmd, frame)
    if stats is not None:
        stats.reset(cmd)
    target.begin(cmd, (*frame.clear_rgb, 1.0))
    if stats is not None:
        stats.begin(cmd)
    renderer.record(cmd, frame)
    if stats is not None:
        stats.end(cmd)
    target.end(cmd)
