"""The renderer's graphics pipelines as named sets with a keyed cache, instead of tuples.

A frame draws with two sets: the sea's (``SeaPipelines``: the tessellated 1 m patches, the far
patches, the rings), which depend on the layer count, the fill mode and the faces culled
(renderer/clouds.py: sea_faces), and the world's (``WorldPipelines``: the sky, the world objects
with and without the fog's estimate beyond the sea, the background clouds), which depend on the
layer count and the fill mode. ``PipelineCache`` builds each on first use and keeps it, so the
viewer's layer and wireframe keys switch without a wait, and a shader reload replaces them all.
A set is compared by identity: a recorded command buffer whose key holds the sets it drew with is
stale once the cache hands out new ones (renderer/clouds.py: Frame.record_key).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from vkclouds.gpu import GpuObject, GraphicsPipeline, GraphicsState
from vkclouds.gpu.shaders import load_spirv
from vkclouds.scene.contracts import AOV, CLOUD_CLAMP, FOG_BEYOND, LAYER_COUNT, LOOK, PARALLAX, VERTEX_LIGHT
from vkclouds.scene.objects import CLOUD_DTYPE, VERTEX_DTYPE
from vkclouds.scene.plane import CORNER_DTYPE

CLOUD_STAGES = {"vert": "clouds.vert", "tesc": "clouds.tesc", "tese": "clouds.tese", "frag": "clouds.frag"}
FLAT_STAGES = {"vert": "clouds_flat.vert", "frag": "clouds.frag"}
FAR_STAGES = {"vert": "clouds_far.vert", "frag": "clouds.frag"}
RING_STAGES = {"vert": "clouds_ring.vert", "frag": "clouds.frag"}
SKY_STAGES = {"vert": "sky.vert", "frag": "sky.frag"}
OBJECT_STAGES = {"vert": "objects.vert", "frag": "objects.frag"}
BACKGROUND_STAGES = {"vert": "background.vert", "frag": "background.frag"}
CLOUD_MESH_STAGES = {"vert": "cloud_mesh.vert", "tesc": "cloud_mesh.tesc", "tese": "cloud_mesh.tese", "frag": "cloud_mesh.frag"}
DIRECT_MESH_STAGES = {"vert": "cloud_mesh_direct.vert", "frag": "cloud_mesh.frag"}
# the deferred path: the sea's geometry writes the surface buffer, the light pass lights it
SURFACE_FRAG = "clouds_surface.frag"
LIGHT_STAGES = {"vert": "display.vert", "frag": "sea_light.frag"}
LIGHT_MS_STAGES = {"vert": "display.vert", "frag": "sea_light_ms.frag"}
ALL_STAGES = (
    CLOUD_STAGES,
    FLAT_STAGES,
    FAR_STAGES,
    RING_STAGES,
    SKY_STAGES,
    OBJECT_STAGES,
    BACKGROUND_STAGES,
    CLOUD_MESH_STAGES,
    DIRECT_MESH_STAGES,
    {"frag": SURFACE_FRAG},
    LIGHT_STAGES,
    LIGHT_MS_STAGES,
)
# how a frame draws the sea: "forward" (each fragment lit: the AOVs, the flat baseline),
# "deferred" (the geometry pass writes the surface buffer, the light pass lights each pixel
# once), "depth" (the forward frame with the sea's geometry alone, no fragment stage: with the
# deferred light pass, the benchmark's floor of a design that lights each pixel once, shade_once_ms)
PATHS = ("forward", "deferred", "depth")

_FLOAT_FORMATS = {1: "VK_FORMAT_R32_SFLOAT", 2: "VK_FORMAT_R32G32_SFLOAT", 3: "VK_FORMAT_R32G32B32_SFLOAT", 4: "VK_FORMAT_R32G32B32A32_SFLOAT"}


def vertex_input(dtype: np.dtype, attributes: tuple[tuple[str, ...], ...] | None = None) -> dict:
    """A pipeline's vertex input (one binding) derived from the numpy ``dtype`` its buffer holds:
    the stride, and location i for the i-th of ``attributes`` (a group of consecutive float32
    fields read as one vector; default: each field its own), at its first field's offset."""
    groups = attributes or tuple((name,) for name in dtype.names)
    out = []
    for location, group in enumerate(groups):
        offset = dtype.fields[group[0]][1]
        comps = 0
        for name in group:
            sub, at = dtype.fields[name][:2]
            if sub.base != np.float32 or at != offset + 4 * comps:
                raise ValueError(f"{name}: a vertex attribute is consecutive float32 fields")
            comps += max(1, int(np.prod(sub.shape)))
        out.append((location, 0, _FLOAT_FORMATS[comps], offset))
    return dict(vertex_bindings=((0, dtype.itemsize),), vertex_attributes=tuple(out))


OBJECT_INPUT = vertex_input(VERTEX_DTYPE)  # glsl/objects.vert: position, normal, albedo
CORNER_INPUT = vertex_input(CORNER_DTYPE)  # the plane's patch corners and the rings' lattice
CLOUD_MESH_INPUT = vertex_input(CLOUD_DTYPE, (("position",), ("normal",), ("share", "spacing")))  # glsl/cloud_mesh*.vert


def load_stage_code() -> dict[str, bytes]:
    """The SPIR-V of every graphics stage the renderer uses, read once: pipelines built later
    (another layer count, a culling side) use the same code as those built with it, whatever
    spirv/ holds by then (a reload reads it again)."""
    return {name: load_spirv(name) for stages in ALL_STAGES for name in stages.values()}


def code_of(stages: dict[str, str], code: dict[str, bytes]) -> dict[str, bytes]:
    return {stage: code[name] for stage, name in stages.items()}


@dataclass(frozen=True)
class SeaKey:
    layers: int
    wireframe: bool
    faces: str | None  # a VkCullModeFlagBits name, None: no culling
    look: int = 0  # the LOOK specialisation constant (vkclouds/scene/layouts.py, look_bits)
    path: str = "forward"  # PATHS


@dataclass(frozen=True)
class WorldKey:
    layers: int
    wireframe: bool
    meshes: bool = False  # some object has the cloud material: its tessellated pipelines too
    mesh_faces: str | None = None  # the cloud meshes' faces culled (a VkCullModeFlagBits name; None: none)
    look: int = 0  # the LOOK specialisation constant (vkclouds/scene/layouts.py, look_bits)
    path: str = "forward"  # "forward" or "deferred" (a "depth" frame draws the world forward)


@dataclass(eq=False)
class SeaPipelines:
    tessellated: GraphicsPipeline
    far: GraphicsPipeline
    ring: GraphicsPipeline


@dataclass(eq=False)
class WorldPipelines:
    sky: GraphicsPipeline
    objects: GraphicsPipeline  # with the fog's estimate beyond the drawn sea
    objects_near: GraphicsPipeline  # without it (every object within the rim fade's start)
    background: GraphicsPipeline
    cloud_mesh: GraphicsPipeline | None = None  # cloud-material meshes, with the estimate beyond (WorldKey.meshes)
    cloud_mesh_near: GraphicsPipeline | None = None  # ... and without it
    direct_mesh: GraphicsPipeline | None = None  # ... untessellated (every edge at level 1), with the estimate
    direct_mesh_near: GraphicsPipeline | None = None  # ... and without it
    vertex_lit_mesh: GraphicsPipeline | None = None  # ... lit from its vertices (triangles of a few pixels), with the estimate
    vertex_lit_mesh_near: GraphicsPipeline | None = None  # ... and without it
    light: GraphicsPipeline | None = None  # the deferred path's light pass (in the target's own render pass)


def _members(pset) -> list:
    return [p for p in (getattr(pset, f.name) for f in fields(pset)) if p is not None]


class PipelineCache(GpuObject):
    """Every graphics pipeline of one renderer (render pass, sample count, layout, AOV), by key."""

    def __init__(
        self,
        ctx,
        render_pass,
        samples: int,
        layout,
        aov: int = 0,
        code: dict[str, bytes] | None = None,
        surface_pass=None,
        float_target: bool = False,
    ):
        """``code``: the stages' SPIR-V (load_stage_code), if the caller has read it already;
        ``surface_pass``: the deferred path's geometry pass (vkclouds/gpu/targets.py:
        surface_render_pass), where the "deferred" sets draw, or None (forward only);
        ``float_target``: the target's colour is a float format (the light pass clamps nothing)."""
        super().__init__(ctx, "the renderer's pipelines")
        self.render_pass, self.samples, self.layout, self.aov = render_pass, samples, layout, int(aov)
        self.surface_pass, self.float_target = surface_pass, float_target
        self.code = code or load_stage_code()
        self._sets: dict = {}
        self._flat = None

    # ------------------------------------------------------------------ lookups
    def sea(self, key: SeaKey) -> SeaPipelines:
        if key not in self._sets:
            self._sets[key] = self._adopt(self._build_sea(key, self.code))
        return self._sets[key]

    def world(self, key: WorldKey) -> WorldPipelines:
        if key not in self._sets:
            self._sets[key] = self._adopt(self._build_world(key, self.code))
        return self._sets[key]

    def flat(self) -> GraphicsPipeline:
        """The untessellated baseline (benchmarks), made on first use."""
        if self._flat is None:
            self._flat = self.keep(self._build_flat(self.code))
        return self._flat

    def reload(self) -> None:
        """Every set built so far, built again from spirv/ (after tools/compile_shaders.py); on
        any error the old ones stay and the error propagates. The caller makes sure the GPU is idle."""
        code = load_stage_code()
        built: dict = {}
        flat = None
        try:
            for key in self._sets:
                built[key] = self._build_sea(key, code) if isinstance(key, SeaKey) else self._build_world(key, code)
            if self._flat is not None:
                flat = self._build_flat(code)
        except BaseException:
            for pset in built.values():
                for p in _members(pset):
                    p.close()
            if flat is not None:
                flat.close()
            raise
        self.drop()
        self.code = code
        self._sets = {key: self._adopt(pset) for key, pset in built.items()}
        self._flat = self.keep(flat) if flat is not None else None

    def drop(self, keep=None) -> None:
        """Close every set (but the keys ``keep`` names; the caller makes sure the GPU is idle)."""
        for key in [k for k in self._sets if keep is None or not keep(k)]:
            for p in _members(self._sets.pop(key)):
                p.close()
        if keep is None and self._flat is not None:
            self._flat.close()
            self._flat = None

    # ------------------------------------------------------------------ building
    def _adopt(self, pset):
        for p in _members(pset):
            self.keep(p)
        return pset

    def _spec(self, layers: int, look: int) -> dict:
        return {LAYER_COUNT.id: int(layers), AOV.id: self.aov, LOOK.id: int(look)}

    def _mode(self, wireframe: bool) -> str:
        return "VK_POLYGON_MODE_LINE" if wireframe and "fillModeNonSolid" in self.ctx.features else "VK_POLYGON_MODE_FILL"

    def _build(self, builders: list) -> list:
        made = []
        try:
            for build in builders:
                made.append(build())
        except BaseException:
            for p in made:
                p.close()
            raise
        return made

    def _pass_of(self, path: str) -> tuple:
        """The render pass a set of ``path`` draws in, and its colour attachments' state."""
        if path == "forward":
            return self.render_pass, {}
        if self.surface_pass is None:
            raise ValueError(f"this renderer has no deferred path (a {path!r} set)")
        return self.surface_pass, {"color_attachments": 3}

    def _build_sea(self, key: SeaKey, code) -> SeaPipelines:
        ctx, lay = self.ctx, self.layout
        rp, attach = self._pass_of("forward" if key.path == "depth" else key.path)
        if key.path == "deferred":  # the surface buffer, not the colour
            attach = {**attach, "write_mask": (False, True, True)}
        elif key.path == "depth":  # nothing but the depth
            attach = {**attach, "write_mask": (False,)}
        spec = self._spec(key.layers, key.look)
        state = {
            "samples": self.samples,
            "polygon_mode": self._mode(key.wireframe),
            "cull_mode": key.faces or "VK_CULL_MODE_NONE",
            **CORNER_INPUT,
            **attach,
        }

        def staged(stages: dict) -> dict:
            if key.path == "forward":
                return stages
            rest = {k: v for k, v in stages.items() if k != "frag"}
            return {**rest, "frag": SURFACE_FRAG} if key.path == "deferred" else rest

        tess, far, ring = (code_of(staged(st), code) for st in (CLOUD_STAGES, FAR_STAGES, RING_STAGES))
        return SeaPipelines(
            *self._build(
                [
                    lambda: GraphicsPipeline(
                        ctx, tess, rp, GraphicsState(patch_control_points=1, **state), layout=lay, spec=spec, label="the cloud-plane pipeline"
                    ),
                    lambda: GraphicsPipeline(
                        ctx, far, rp, GraphicsState(**state), layout=lay, spec={**spec, PARALLAX.id: True}, label="the far cloud-plane pipeline"
                    ),
                    lambda: GraphicsPipeline(
                        ctx, ring, rp, GraphicsState(**state), layout=lay, spec={**spec, PARALLAX.id: True}, label="the ring pipeline"
                    ),
                ]
            )
        )

    def _build_world(self, key: WorldKey, code) -> WorldPipelines:
        ctx, lay, n = self.ctx, self.layout, self.samples
        rp, attach = self._pass_of(key.path)
        if key.path != "forward":  # the colour, not the surface buffer
            attach = {**attach, "write_mask": (True, False, False)}
        spec = self._spec(key.layers, key.look)
        sky, obj, bg, cm, dm = (code_of(st, code) for st in (SKY_STAGES, OBJECT_STAGES, BACKGROUND_STAGES, CLOUD_MESH_STAGES, DIRECT_MESH_STAGES))
        objects = GraphicsState(samples=n, polygon_mode=self._mode(key.wireframe), cull_mode="VK_CULL_MODE_NONE", **OBJECT_INPUT, **attach)
        faces = key.mesh_faces or "VK_CULL_MODE_NONE"
        meshes = GraphicsState(
            samples=n, polygon_mode=self._mode(key.wireframe), cull_mode=faces, patch_control_points=3, **CLOUD_MESH_INPUT, **attach
        )
        direct = GraphicsState(samples=n, polygon_mode=self._mode(key.wireframe), cull_mode=faces, **CLOUD_MESH_INPUT, **attach)
        behind = {"depth_write": False, "depth_compare": "VK_COMPARE_OP_LESS_OR_EQUAL", **attach}
        light_builder = []
        if key.path != "forward":
            light = code_of(LIGHT_MS_STAGES if n > 1 else LIGHT_STAGES, code)
            light_state = GraphicsState(samples=n, depth_test=False, depth_write=False)
            light_spec = {**spec, CLOUD_CLAMP.id: not self.float_target}
            light_builder = [
                lambda: GraphicsPipeline(ctx, light, self.render_pass, light_state, layout=lay, spec=light_spec, label="the sea's light pass")
            ]
        mesh_builders = []
        if key.meshes:
            mesh_builders = [
                lambda: GraphicsPipeline(ctx, cm, rp, meshes, layout=lay, spec=spec, label="the cloud-mesh pipeline"),
                lambda: GraphicsPipeline(ctx, cm, rp, meshes, layout=lay, spec={**spec, FOG_BEYOND.id: False}, label="the near cloud-mesh pipeline"),
                lambda: GraphicsPipeline(ctx, dm, rp, direct, layout=lay, spec=spec, label="the direct cloud-mesh pipeline"),
                lambda: GraphicsPipeline(
                    ctx, dm, rp, direct, layout=lay, spec={**spec, FOG_BEYOND.id: False}, label="the near direct cloud-mesh pipeline"
                ),
                lambda: GraphicsPipeline(
                    ctx, dm, rp, direct, layout=lay, spec={**spec, VERTEX_LIGHT.id: True}, label="the vertex-lit cloud-mesh pipeline"
                ),
                lambda: GraphicsPipeline(
                    ctx,
                    dm,
                    rp,
                    direct,
                    layout=lay,
                    spec={**spec, FOG_BEYOND.id: False, VERTEX_LIGHT.id: True},
                    label="the near vertex-lit cloud-mesh pipeline",
                ),
            ]
        made = self._build(
            [
                lambda: GraphicsPipeline(ctx, sky, rp, GraphicsState(samples=n, **behind), layout=lay, spec=spec, label="the sky pipeline"),
                lambda: GraphicsPipeline(ctx, obj, rp, objects, layout=lay, spec=spec, label="the world-object pipeline"),
                lambda: GraphicsPipeline(
                    ctx, obj, rp, objects, layout=lay, spec={**spec, FOG_BEYOND.id: False}, label="the near world-object pipeline"
                ),
                # (on the deferred path drawn after the light pass, blended over the lit sea: in the target's own pass)
                lambda: GraphicsPipeline(
                    ctx,
                    bg,
                    self.render_pass,
                    GraphicsState(samples=n, blend=True, depth_write=False, depth_compare="VK_COMPARE_OP_LESS_OR_EQUAL"),
                    layout=lay,
                    spec=spec,
                    label="the background-cloud pipeline",
                ),
                *mesh_builders,
                *light_builder,
            ]
        )
        light_pipeline = made.pop() if light_builder else None
        return WorldPipelines(*made, light=light_pipeline)

    def _build_flat(self, code) -> GraphicsPipeline:
        state = GraphicsState(samples=self.samples, **CORNER_INPUT)
        return GraphicsPipeline(self.ctx, code_of(FLAT_STAGES, code), self.render_pass, state, layout=self.layout, label="the flat-plane pipeline")

    def _before_close(self) -> None:
        self._sets = {}
        self._flat = None
