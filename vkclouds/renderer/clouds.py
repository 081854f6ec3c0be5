"""The cloud renderer and ``record_frame``, the one draw path of capture, benchmark and viewer.

A frame is GPU-driven: the CPU fills the slot's uniforms (the levels' snapped origins, the
camera, the config) and submits. The command buffer runs the compute passes first (the culling
pass: every 1 m patch and ring block against the frustum, the rim fade and the fog, written as
indirect draws and their counts; the noise-plane pass), then the render pass's draw passes: the
world objects, the sea (the tessellated 1 m level, its far patches as triangles, the rings: one
lattice, the level as the instance), the sky where nothing is and the background clouds
(renderer/passes.py), and a client's tails after the render pass (the display's LUT, an AOV view).
The frame is one declared list of these steps (FRAME_STEPS, then the tails: ``Frame.steps``):
each names itself, says where it runs and what of the frame its commands depend on, and the
pass names, the timestamps and the record key are read off that list. What a command buffer
records depends only on its record key (``Frame.record_key``: each step's part), so callers
record it once and resubmit it while the key holds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vkclouds.colour import srgb_to_linear
from vkclouds.errors import ConfigError
from vkclouds.gpu import GpuObject
from vkclouds.gpu.commands import compute_to_draw_barrier, draw_to_compute_barrier
from vkclouds.gpu.memory import Sampler, sampled_image, uniform_buffer, volume_image
from vkclouds.gpu.pipelines import PipelineLayout, reflected_bindings
from vkclouds.gpu.selection import draw_path_for
from vkclouds.gpu.targets import SURFACE_FORMAT, SurfaceBuffer, end_pass, surface_render_pass
from vkclouds.renderer.passes import (
    TESS_VERTICES_PER_DRAW,
    BackgroundPass,
    CullPass,
    GeometryEnd,
    LightPass,
    ObjectsPass,
    RenderPassEnd,
    SeaPass,
    SkyPass,
    SlicePass,
)
from vkclouds.renderer.pipelines import (
    CLOUD_STAGES,
    CORNER_INPUT,
    OBJECT_INPUT,
    PATHS,
    PipelineCache,
    SeaKey,
    SeaPipelines,
    WorldKey,
    WorldPipelines,
    load_stage_code,
)
from vkclouds.scene.camera import Camera
from vkclouds.scene.contracts import (
    FRAME_BINDING,
    HEIGHTS_BINDING,
    PLANES_BINDING,
    SURFACE_BINDING,
    SURFACE_MORE_BINDING,
    VOLUME_BINDING,
    WEATHER_BINDING,
)
from vkclouds.scene.layouts import FRAME_DTYPE, frame_params, frame_uniforms, look_bits
from vkclouds.scene.plane import PlaneMesh, RingMesh, build_plane, build_ring, plane_half, ring_half, snap_origin
from vkclouds.schema import fmt_num
from vkclouds.weather import check_map, load_map
from vkclouds.worley.volume import sea_texels

__all__ = [
    "CloudRenderer",
    "FRAME_STEPS",
    "DEFERRED_STEPS",
    "Frame",
    "pass_figures",
    "PASS_NAMES",
    "IN_RENDER_PASS",
    "RENDER_PASS",
    "STAGES",
    "record_frame",
    "sea_faces",
    "load_stage_code",
    "CLOUD_STAGES",
    "CORNER_INPUT",
    "OBJECT_INPUT",
    "TESS_VERTICES_PER_DRAW",
]


@dataclass(frozen=True)
class FramePipelines:
    """The pipeline sets one frame draws with (the flat baseline only when it is drawn)."""

    sea: SeaPipelines
    world: WorldPipelines
    flat: object = None


# The frame, as one declared list: the steps a CloudRenderer records, in this order. Each is an
# object of renderer/passes.py with its ``name`` (the timestamps', the viewer's and the
# inspector's), its ``stage`` (STAGES) and ``key(frame)``, what of the frame its commands depend
# on; ``record(cmd, frame)`` records it. A client adds its tails after them (Frame.with_tails).
FRAME_STEPS = (CullPass, SlicePass, ObjectsPass, SeaPass, SkyPass, BackgroundPass, RenderPassEnd)
# ... on the deferred path (render.shading; CloudRenderer's ``color_format``): the draws in the
# geometry pass, then the light pass in the target's own, and the background clouds blended over
# the lit sea there
DEFERRED_STEPS = (CullPass, SlicePass, ObjectsPass, SeaPass, SkyPass, GeometryEnd, LightPass, BackgroundPass, RenderPassEnd)
PASS_NAMES = tuple(step.name for step in DEFERRED_STEPS)  # every step's name a frame of either path has
# the steps inside a render pass (its draws and its end): where a device rasterises a render
# pass's draws at its end (llvmpipe bins them; a tiled GPU does alike), a timestamp between two
# draws measures nothing of theirs, and only their sum is the render pass's time
IN_RENDER_PASS = tuple(dict.fromkeys(step.name for step in DEFERRED_STEPS if step.stage in ("draw", "end")))
RENDER_PASS = RenderPassEnd.label
_ENDS = {step.name: step for step in DEFERRED_STEPS if step.stage == "end"}


def pass_figures(names) -> dict[str, str]:
    """Where a device times only whole render passes: the figure each step of a frame's
    ``names`` counts in. A render pass of one draw is that draw's (its end included); one of
    several is the light pass where it lights the sea, else its end's label (the geometry pass,
    the forward path's render pass); a step outside render passes is its own."""
    out: dict[str, str] = {}
    run: list[str] = []
    for n in names:
        if n in _ENDS:
            figure = run[0] if len(run) == 1 else "light pass" if "light" in run else _ENDS[n].label
            for k in (*run, n):
                out[k] = figure
            run = []
        elif n in IN_RENDER_PASS:
            run.append(n)
        else:
            out[n] = n
    for k in run:
        out[k] = k
    return out


# where a step runs, in the order a frame's steps must come: "compute" before the render pass (a
# barrier before them waits for the last frame's draws, one after hands their output to the
# draws), "draw" inside it, "end" its end (RenderPassEnd), "tail" after it in the frame's
# commands (the display's LUT, an AOV view), "own" in commands of its own after the frame's (the
# viewer's panel: a timestamp of the frame's queries, nothing recorded here)
STAGES = ("compute", "draw", "end", "tail", "own")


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
    mesh_tessellated: tuple = ()  # the cloud-material objects, nearest first: (object, level of detail, path): ObjectsPass.tessellated
    faces: str | None = None  # the sea's faces culled (a VkCullModeFlagBits name; None: none), see sea_faces
    params: object = None  # the frame's decisions its uniforms were filled from (scene/layouts.py: FrameParams)
    renderer: object = None
    pipelines: FramePipelines | None = None  # the sets it draws with (chosen by prepare)
    set: object = None  # the slot's descriptor set of the draws
    steps: tuple = field(default=())  # what record_frame records, in order: the renderer's steps (FRAME_STEPS), then the tails
    image: int = 0  # the swapchain image a tail draws into (0: an offscreen target)
    path: str = "forward"  # how the sea is lit: renderer/pipelines.py, PATHS
    surface_generation: int = 0  # the renderer's surface buffers so far (its descriptor sets were rewritten for each)

    def with_tails(self, *tails, image: int = 0) -> Frame:
        """This frame with ``tails`` (steps of stage "tail" or "own"; None left out) after its
        steps, into swapchain image ``image``."""
        return replace(self, steps=(*self.steps, *(t for t in tails if t is not None)), image=image)

    @property
    def names(self) -> tuple[str, ...]:
        """Each step's name, in order: the timestamps' intervals (record_frame) name by them."""
        return tuple(s.name for s in self.steps)

    def record_key(self) -> tuple:
        """Everything the commands recorded for this frame depend on, each step's part by its
        name: while it holds, a command buffer recorded for an earlier frame draws this one (only
        the uniforms differ). The pipeline sets compare by identity, so a reload, a layer count
        or the fill mode makes a new key."""
        return tuple((s.name, s.key(self)) for s in self.steps if s.stage != "own")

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


def sea_faces(eye_y: float, plane_height: float, bound: float, mirrored: bool, sink: float = 0.0) -> str | None:
    """The sea's faces that no view ray from the eye can meet first, to be culled: from above
    every point the displacement can reach (``bound`` m either side of the plane, and ``sink`` m
    further down: the formations' valleys), a ray meets
    the surface's top side first, so the other side's faces go (and from below, the top side's).
    The top side is the back face in the pipelines' winding (glsl/clouds.frag lights a front
    face as the underside), the other way round where the camera's axes are mirrored. Between
    the two, inside the layer, nothing is culled. It halves the sea's triangles from above on
    grazing views; the surface is a height field (glsl/include/sea.glsl), so no face it drops
    could have shown (the tessellated patches are culled too, their winding the same)."""
    if plane_height - bound - sink <= eye_y <= plane_height + bound:
        return None
    above = eye_y > plane_height
    return "VK_CULL_MODE_FRONT_BIT" if above != mirrored else "VK_CULL_MODE_BACK_BIT"


@functools.lru_cache(maxsize=8)
def _clear_rgb(srgb: tuple) -> tuple:
    """The clear colour for a fog colour (linear; part of the record key)."""
    return tuple(float(x) for x in srgb_to_linear(srgb))


class CloudRenderer(GpuObject):
    """The passes of a frame (renderer/passes.py), their pipelines (renderer/pipelines.py), the
    sea's meshes and per-frame slots, for one render pass and sample count; it owns all of them
    (GpuObject.keep), the noise volume stays its caller's."""

    def __init__(
        self,
        ctx,
        volume,
        render_pass,
        samples: int,
        *,
        radius: float,
        ring_cell: int = 4,
        wireframe: bool = False,
        slots: int = 1,
        objects=(),
        layers: int = 2,
        draw_path: str | None = None,
        face_culling: bool = True,
        aov: int = 0,
        color_format: str | None = None,
    ):
        """``draw_path``: force "count", "multi" or "single" (vkclouds.gpu.selection.DRAW_PATHS;
        by default the best the device has). ``face_culling``: cull the sea's faces no ray can
        meet first (sea_faces; tests turn it off to compare). ``aov``: pipelines that write one
        of AOVS instead of the beauty (into a float target). ``color_format``: the target's
        colour format, for the deferred path (the sea lit once a pixel: DEFERRED_STEPS), which
        the frames take by default; None (and an AOV renderer, or a device without the
        independentBlend feature): the forward path only."""
        path = draw_path or draw_path_for(ctx.features)
        if path not in ("count", "multi", "single"):
            raise ValueError(f"unknown draw path {draw_path!r}")
        if (path == "count" and "drawIndirectCount" not in ctx.features) or (path == "multi" and "multiDrawIndirect" not in ctx.features):
            raise ValueError(f"{ctx.device_name} cannot take the {path!r} draw path")
        super().__init__(ctx, "the cloud renderer")
        self.draw_path = path
        self.volume, self.samples = volume, samples
        self.max_level = float(ctx.limits.maxTessellationGenerationLevel)
        self.spread = volume.spread(0)
        self.face_culling = face_culling
        self.wireframe = wireframe
        self.layer_count = layers
        self.look = 0  # the LOOK specialisation constant of the last frame prepared (look_bits)
        self.render_pass = render_pass
        self.surface_pass = None
        self.surface = None  # the surface buffer of the last size a deferred frame was prepared for (_ensure_surface)
        self.surface_generation = 0  # surface buffers made so far: a frame's record key holds it (the sets were rewritten)
        try:
            if color_format is not None and not aov and "independentBlend" in ctx.features:
                self.surface_pass = surface_render_pass(self, color_format, samples)
            # the first channel with its tangent and binormal differences, one tap a layer
            texels = sea_texels(volume)
            self.sea_image = self.keep(volume_image(ctx, texels.shape[0], "rgba16f", "the sea's noise and tangent differences"))
            self.sea_image.upload(texels)
            self.mesh: PlaneMesh = build_plane(radius, ring_cell)
            self.ring: RingMesh = build_ring(ring_half(plane_half(radius, ring_cell), ring_cell))
            self.ubos = [self.keep(uniform_buffer(ctx, FRAME_DTYPE.itemsize, f"the frame uniforms ({i})")) for i in range(slots)]
            sampler = volume.sampler
            self.cull = self.keep(CullPass(ctx, self.mesh, self.ring, self.ubos, self.sea_image, sampler, self.max_level, path))
            self.slices = self.keep(SlicePass(ctx, self.ubos, self.sea_image, sampler))
            self.objects = self.keep(ObjectsPass(ctx, objects))
            self.sea = self.keep(SeaPass(ctx, self.mesh, self.ring, self.cull))
            self.sky, self.background = SkyPass(), BackgroundPass()
            # every draw's descriptors, as their shaders declare them; one set a slot
            code = load_stage_code()
            self.layout = self.keep(PipelineLayout(ctx, reflected_bindings(code), 0, (), slots, "the cloud pipelines"))
            # the weather map: a white texel until a map is given (weather_at reads it only then)
            self.weather_sampler = self.keep(Sampler(ctx, repeat=True, linear=True))
            self.weather_image = None
            self.weather_source = (
                None  # what the map came from: (path, mtime, size) of a file, "array" (an API caller's: it wins over clouds.weather_map), or None
            )
            self.sets = []
            for i, ubo in enumerate(self.ubos):
                s = self.layout.allocate_set()
                s.write_buffer(FRAME_BINDING.binding, ubo)
                s.write_image(VOLUME_BINDING.binding, self.sea_image, sampler)
                s.write_image(PLANES_BINDING.binding, self.slices.slices[i], sampler, layout="VK_IMAGE_LAYOUT_GENERAL")
                s.write_image(HEIGHTS_BINDING.binding, self.slices.heights[i], sampler, layout="VK_IMAGE_LAYOUT_GENERAL")
                self.sets.append(s)
            self._upload_weather(np.ones((2, 2, 2), np.float32))
            self.surface_sampler = self.keep(Sampler(ctx, repeat=False, linear=False))  # (texel fetches: no filter)
            # every binding of a set is written before it is bound (lavapipe reads them all):
            # the surface buffer's, until surface_for writes the target's, a texel of none
            self.no_surface = self.keep(sampled_image(ctx, (1, 1, 1), SURFACE_FORMAT, "the surface buffer's placeholder"))
            self.no_surface.upload(np.zeros((1, 1, 1, 4), np.uint32))
            for s in self.sets:
                for b in (SURFACE_BINDING, SURFACE_MORE_BINDING):
                    s.write_image(b.binding, self.no_surface, self.surface_sampler)
            floats = color_format is not None and "FLOAT" in color_format
            self.pipelines = self.keep(PipelineCache(ctx, render_pass, samples, self.layout, aov, code, self.surface_pass, floats))
            # the sets a first frame draws with, built now (a later layer count or culling side on first use)
            path = self.default_path(False)
            self.pipelines.sea(SeaKey(layers, wireframe, None, path=path))
            self.pipelines.world(WorldKey(layers, wireframe, self.objects.has_clouds, self.objects.mesh_faces(False), path=path))
        except BaseException:
            self.close()
            raise

    @functools.cached_property
    def steps(self) -> tuple:
        """The frame's steps, as FRAME_STEPS declares them: this renderer's passes in that order."""
        return tuple(self._mine[step] for step in FRAME_STEPS)

    @functools.cached_property
    def deferred_steps(self) -> tuple:
        """... and as DEFERRED_STEPS declares them."""
        return tuple(self._mine[step] for step in DEFERRED_STEPS)

    @functools.cached_property
    def _mine(self) -> dict:
        passes = (self.cull, self.slices, self.objects, self.sea, self.sky, self.background, RenderPassEnd(), GeometryEnd(), LightPass())
        return {type(p): p for p in passes}

    def default_path(self, flat: bool, shading: str = "auto") -> str:
        """How a frame lights the sea unless told: render.shading's choice (``shading``; "auto":
        forward, the faster on lavapipe, until a GPU's figures choose otherwise) where this
        renderer can draw it (the flat baseline is forward: its benchmark compares the forward sea
        with it)."""
        if self.surface_pass is None or flat or shading != "deferred":
            return "forward"
        return "deferred"

    def surface_for(self, target) -> SurfaceBuffer:
        """The surface buffer a deferred frame into ``target`` draws with (prepare made it for
        the frame's size)."""
        if self.surface is None or not self.surface.fits(target):
            raise ValueError(f"a deferred frame for {target.width}x{target.height} ({target.samples} samples) was not prepared for that size")
        return self.surface

    def _ensure_surface(self, width: int, height: int) -> None:
        """A surface buffer of ``width`` x ``height`` (made, and written into every slot's
        descriptor set, where the last one has another size: the GPU is waited for first, and
        every command buffer recorded before is stale: ``surface_generation`` is in every
        frame's record key)."""
        s = self.surface
        if s is not None and (s.width, s.height) == (width, height):
            return
        self.ctx.wait_idle()
        if s is not None:
            self.release(s)
            s.close()
            self.surface = None
        self.surface = self.keep(SurfaceBuffer(self.ctx, self.surface_pass, width, height, self.samples))
        self.surface_generation += 1
        read = "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL"
        for d in self.sets:
            d.write_image(SURFACE_BINDING.binding, self.surface.images[0], self.surface_sampler, layout=read)
            d.write_image(SURFACE_MORE_BINDING.binding, self.surface.images[1], self.surface_sampler, layout=read)

    def _upload_weather(self, texels: np.ndarray) -> None:
        """Replace the weather map's image by ``texels`` (check_map's [rows, columns, 2]): the GPU
        is idle first (a frame in flight may sample the old one)."""
        h, w, _ = texels.shape
        limit = int(self.ctx.limits.maxImageDimension2D)
        if max(h, w) > limit:
            raise ConfigError(f"clouds.weather_map: {w} x {h} texels is more than {self.ctx.device_name} holds ({limit} a side)")
        rgba = np.ones((1, h, w, 4), np.float16)
        rgba[0, ..., :2] = texels
        image = sampled_image(self.ctx, (w, h, 1), "VK_FORMAT_R16G16B16A16_SFLOAT", "the weather map")
        try:
            image.upload(rgba)
        except BaseException:
            image.close()
            raise
        if self.weather_image is not None:
            self.ctx.wait_idle()
            self.release(self.weather_image)
            self.weather_image.close()
        self.weather_image = self.keep(image)
        for s in self.sets:
            s.write_image(WEATHER_BINDING.binding, image, self.weather_sampler)

    def look_for(self, cfg) -> int:
        """The LOOK bits ``cfg`` draws with (its weather map loaded first, as a frame's would be)."""
        return look_bits(cfg.clouds, cfg.light, self._sync_weather(cfg))

    def set_weather(self, texels) -> None:
        """Draw with the weather map ``texels`` (a numpy array: check_map's shapes and types),
        in place of clouds.weather_map's file; None goes back to the file."""
        if texels is None:
            self.weather_source = None
            return
        self._upload_weather(check_map(texels, "the weather map"))
        self.weather_source = "array"

    def _sync_weather(self, cfg) -> bool:
        """Load clouds.weather_map when it names another file than the one loaded, or the file
        changed on disk (the viewer sees a repainted map); whether a map is in use."""
        if self.weather_source == "array":
            return True
        path = cfg.clouds.weather_map
        if not path:
            return False
        p = Path(path).expanduser()
        try:
            st = p.stat()
            key = (str(p), st.st_mtime_ns, st.st_size)
        except OSError:
            key = (str(p), None, None)
        if key != self.weather_source:
            self._upload_weather(load_map(p))
            self.weather_source = key
        return True

    def set_layers(self, layers: int) -> None:
        """Draw with pipelines specialised for ``layers`` noise layers (built on first use and
        kept: a pipeline a frame in flight uses is never destroyed here)."""
        self.layer_count = int(layers)

    def set_wireframe(self, on: bool) -> None:
        """Wireframe (fillModeNonSolid) or filled; the other mode's pipelines are dropped (the
        caller makes sure the GPU is idle)."""
        if on != self.wireframe:
            self.wireframe = on
            self.pipelines.drop(keep=lambda key: key.wireframe == on)

    def reload(self) -> None:
        """Rebuild every pipeline from spirv/ (after tools/compile_shaders.py); on any error the old
        ones stay and the error propagates. The caller makes sure the GPU is idle."""
        self.pipelines.reload()

    def frame_pipelines(self, faces: str | None, flat: bool, mirrored: bool = False, path: str = "forward") -> FramePipelines:
        sea = self.pipelines.sea(SeaKey(self.layer_count, self.wireframe, faces, self.look, path))
        world = self.pipelines.world(
            WorldKey(
                self.layer_count,
                self.wireframe,
                self.objects.has_clouds,
                self.objects.mesh_faces(mirrored),
                self.look,
                "deferred" if path == "deferred" else "forward",
            )
        )
        return FramePipelines(sea, world, self.pipelines.flat() if flat else None)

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
        path: str | None = None,
    ) -> Frame:
        """CPU side of a frame: the uniforms into ``slot`` (which the GPU must be done with); the
        culling and LOD are the GPU's (CullPass). ``keep_all`` turns culling off; ``path``: how the
        sea is lit (renderer/pipelines.py: PATHS; default_path unless given)."""
        path = path or self.default_path(flat, cfg.render.shading)
        if path not in PATHS or (path != "forward" and flat) or (path == "deferred" and self.surface_pass is None):
            raise ValueError(f"this renderer cannot draw a {path!r} frame" + (" of the flat baseline" if flat else ""))
        if path == "deferred":
            self._ensure_surface(width, height)
        c = cfg.clouds
        m = self.mesh
        if c.ring_cell != m.ring_cell or plane_half(c.radius, c.ring_cell) != plane_half(m.radius, m.ring_cell):
            # the uniforms would describe another mesh than the one drawn: cracks, not an error
            raise ConfigError(
                f"clouds.radius and clouds.ring_cell are fixed per renderer: it was made for {fmt_num(m.radius)} m and "
                f"{m.ring_cell} m rings, not {fmt_num(c.radius)} m and {c.ring_cell} m; make a new one"
            )
        self.set_layers(len(c.layers))
        if origin is None:  # tests force another origin to show that it does not change the picture
            origin = snap_origin(camera.position[0], camera.position[2], 0, self.mesh.ring_cell)
        # the frame's decisions first, then the uniforms filled from them
        params = frame_params(c, cfg.noise.cells[0], camera, width, height, self.spread)
        u = frame_uniforms(cfg, camera, origin, self.volume.means[0], self.max_level, width, height, self.spread, params)
        self.look = look_bits(c, cfg.light, self._sync_weather(cfg))
        self.ubos[slot].write(u)
        faces = (
            # (the formations only sink: the layers alone rise above the plane)
            sea_faces(camera.position[1], c.height, params.displacement_bound - c.formations, params.mirrored, c.formations)
            if self.face_culling and not flat
            else None
        )
        return Frame(
            slot,
            camera,
            origin,
            u,
            params.level_count,
            _clear_rgb(tuple(cfg.fog.color)),
            flat,
            keep_all,
            background_count=cfg.background.count if cfg.background.enabled else 0,
            objects_beyond=self.objects.beyond(camera, c),
            mesh_tessellated=self.objects.tessellated(camera, params, c),
            faces=faces,
            params=params,
            renderer=self,
            pipelines=self.frame_pipelines(faces, flat, params.mirrored, path),
            set=self.sets[slot],
            steps=self.deferred_steps if path == "deferred" else self.steps,
            path=path,
            surface_generation=self.surface_generation,
        )

    def culled(self, slot: int = 0, lists: bool = True) -> Culled:
        """What the culling pass wrote into ``slot`` (after the GPU is done with its frame);
        ``lists=False`` leaves the index lists out (empty arrays) and reads no device memory."""
        c = self.cull
        counts, cmds, idx = c.read(slot, lists)
        n = self.mesh.patches
        near_cmds = cmds[: counts[0]]
        near_draws = [(int(r[2]), int(r[0])) for r in near_cmds if r[0]]
        near = int(near_cmds[:, 0].sum())
        far = int(cmds[c.near_max, 0]) // 6 if counts[1] else 0
        rings = []
        for region, count in ((c.near_max + 1, counts[2]), (c.near_max + 1 + c.ring_max, counts[3])):
            rings += [(int(r[2]), int(r[0]), int(r[4])) for r in cmds[region : region + count]]
        if not lists:
            return Culled(near, near_draws, np.zeros(0, np.uint32), far, np.zeros((0, 6), np.uint32), rings)
        return Culled(near, near_draws, idx[:near].copy(), far, idx[n : n + 6 * far].reshape(-1, 6).copy(), rings)


def record_frame(cmd, target, frame: Frame, *, stats=None, timestamps=None) -> None:
    """Record one whole frame into ``target`` (offscreen or swapchain image): the one draw path,
    ``frame.steps`` in order. The compute steps (culling, noise planes) run first, outside the
    render passes, and one barrier hands their output to the draw steps (objects, sea, sky,
    background clouds; on the deferred path the light after them); each run of draw steps is a
    render pass that the end step after it begins and ends ("geometry", "finish"), and the tails
    follow. ``timestamps`` (a TimestampQueries of at least len(frame.steps) + 1): stamp 0 before
    the frame, stamp i + 1 after step i (the viewer's per-pass times; an "own" step's stamp is
    its own commands'), an end step's once its render pass has ended. ``stats`` (pipeline
    statistics) count the first render pass's draws (every draw of the sea and the world)."""
    kinds = [s.stage for s in frame.steps]
    ends = [i for i, k in enumerate(kinds) if k == "end"]
    first = kinds.index("draw") if "draw" in kinds else -1
    order = [STAGES.index(k) for k in kinds[ends[-1] + 1 :]] if ends else []
    if (
        not ends
        or first < 0
        or any(k != "compute" for k in kinds[:first])
        or any(k not in ("draw", "end") for k in kinds[first : ends[-1] + 1])
        or any(kinds[i - 1] != "draw" for i in ends)  # (every render pass draws something)
        or order != sorted(order)
        or any(o < STAGES.index("tail") for o in order)
    ):
        raise ValueError(f"a frame's steps go compute, draw, one end, tails: got {kinds}")
    if timestamps is not None:
        timestamps.reset(cmd)
        timestamps.write(cmd, 0, "top")
    draw_to_compute_barrier(cmd)
    stage = "compute"
    counting = False
    for i, step in enumerate(frame.steps):
        if step.stage == "own":
            break
        if stage in ("compute", "end") and step.stage == "draw":
            if stage == "compute":
                compute_to_draw_barrier(cmd)
                if stats is not None:
                    stats.reset(cmd)
            # the render pass of this run of draws: its end step's
            frame.steps[next(k for k in ends if k > i)].begin(cmd, target, frame)
            if stats is not None and stage == "compute":
                stats.begin(cmd)
                counting = True
        stage = step.stage
        if stage == "end":
            if counting:
                stats.end(cmd)
                counting = False
            if i == ends[-1]:
                target.end(cmd)
            else:
                end_pass(cmd)
        else:
            step.record(cmd, frame)
        if timestamps is not None:
            timestamps.write(cmd, i + 1)
