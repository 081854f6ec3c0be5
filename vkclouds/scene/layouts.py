"""The Frame uniform block, declared once (FRAME_MEMBERS): the std140 numpy dtype, the GLSL
block of glsl/include/frame.glsl (generated), and the values of one frame from the config and
camera, by member name (pure numpy; no Vulkan)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vkclouds.colour import srgb_to_linear
from vkclouds.scene.camera import Camera, frustum_planes
from vkclouds.scene.contracts import Field, Struct
from vkclouds.scene.daylight import daylit
from vkclouds.scene.plane import level_cell, level_count, level_origins, morph_band, plane_half, ring_half

MAX_LAYERS = 4
MAX_LEVELS = 16  # the 1 m plane and up to 15 rings (clouds.far_radius / clouds.radius <= 2^14)


def Member(name: str, type: str, count: int = 0, doc: str = "") -> Field:
    """One member of the Frame uniform block: GLSL type, array length (0: none), what it holds."""
    return Field(type, name, doc, max(count, 1))


# The Frame uniform block, declared once: glsl/include/frame.glsl is generated from this list
# (tools/compile_shaders.py writes it; --check and tests/unit/test_schema.py fail when it is stale),
# and FRAME_DTYPE below mirrors it with std140 offsets.
FRAME_MEMBERS = (
    Member("view_proj", "mat4", doc="world -> clip"),
    Member("inv_view_proj", "mat4", doc="clip -> world"),
    Member("frustum", "vec4", 6, "world-space planes (xyz normal inward, w distance)"),
    Member("layers", "vec4", MAX_LAYERS, "per noise layer: tiling factor, displacement x weight (m), bump, feature size (m)"),
    Member("layer_warp", "vec4", MAX_LAYERS + 1, "per noise layer, then the coverage field: cos, sin of its rotation, its offset (u, v)"),
    Member("coverage", "vec4", doc="the coverage field: 1 / period (1/m), amount, clearing edge, softness (glsl/include/sea.glsl)"),
    Member("fields", "vec4", doc="the formations: how far their valleys calm the puffs, 0, 1 / period (1/m), height (m)"),
    Member("shadows", "vec4", doc="the formations' shadows: strength, softness (slope), valley occlusion; their feature size (m)"),
    Member("weather", "vec4", doc="the weather map: x, z of its corner (m), 1 / its extent along x, z (1/m)"),
    Member("rings", "vec4", MAX_LEVELS, "per sea level (0: the 1 m plane): x, z origin (m), cell size (m), doublings it morphs by"),
    Member("camera_pos", "vec3", doc="m"),
    Member("time", "float", doc="s"),
    Member("plane_origin", "vec2", doc="x, z of the snapped 1 m level's origin (m)"),
    Member("plane_height", "float", doc="m"),
    Member("plane_half", "float", doc="half side of the 1 m plane (m; clouds.radius up to a multiple of clouds.ring_cell)"),
    Member("screen_size", "vec2", doc="px"),
    Member("focal_px", "float", doc="focal length in pixels"),
    Member("edge_px", "float", doc="tessellation target edge length (px)"),
    Member("max_level", "float", doc="tessellation level cap (the config's, clamped to the device's)"),
    Member("displacement_bound", "float", doc="largest distance a vertex moves (m)"),
    Member("fade_start", "float", doc="where the sea starts fading into the fog (m from the camera, across)"),
    Member("fade_end", "float", doc="where it has faded (m from the camera, across)"),
    Member("tiling", "vec3", doc="noise periods per 100 m"),
    Member("noise_mean", "float", doc="measured mean of the volume's first channel"),
    Member("scroll", "vec3", doc="noise scroll per second"),
    Member("noise_spread", "float", doc="largest |value - mean| of the first channel"),
    Member("sun_dir", "vec3", doc="towards the sun"),
    Member("wrap", "float", doc="wrapped diffuse"),
    Member("sun_color", "vec3", doc="linear rgb x intensity"),
    Member("ambient", "float", doc="ambient strength"),
    Member("sky_ambient", "vec3", doc="linear rgb"),
    Member("fog_start", "float", doc="m"),
    Member("bounce_ambient", "vec3", doc="linear rgb"),
    Member("fog_end", "float", doc="m"),
    Member("albedo", "vec3", doc="linear rgb"),
    Member("fog_band", "float", doc="m below the estimated cloud surface"),
    Member("fog_color", "vec3", doc="linear rgb"),
    Member("fog_clouds", "float", doc="1: estimate the cloud surface beyond the mesh"),
    Member("sky_zenith", "vec3", doc="linear rgb"),
    Member("bg_distance", "float", doc="background ring radius (m)"),
    Member("sky_horizon", "vec3", doc="linear rgb"),
    Member("bg_height", "float", doc="background base height above the plane (m)"),
    Member("bg_color", "vec3", doc="linear rgb"),
    Member("bg_size", "float", doc="background billboard width (m)"),
    Member("bg_count", "float", doc="background billboards drawn (0: none)"),
    Member("bg_coverage", "float"),
    Member("bg_transmission", "float"),
    Member("bg_phase_g", "float"),
    Member("bg_silver", "float"),
    Member("bg_azimuth", "float", doc="radians"),
    Member("bg_seed", "float", doc="0 .. 1023"),
    Member("fog_cull", "float", doc="the sea is culled where distance x haze reaches this (m): FOG_CULL fogged"),
    Member("morph_start", "float", doc="a level morphs into the next from this Chebyshev distance (half the next level's cells)"),
    Member("morph_end", "float", doc="... to this one, where it is the next level's grid"),
    Member("band_px", "float", doc="a layer fades out where its features project below this (px)"),
    Member("fog_falloff", "float", doc="fog density height scale above the plane (m; 0: uniform)"),
    Member("beyond_cell", "float", doc="cell size the band limit assumes beyond the last level (m)"),
    Member("level_count", "float", doc="sea levels drawn, the 1 m plane included"),
    Member("mirrored", "float", doc="1: the camera's axes are left-handed (cube-map faces), front faces are the sea's top"),
    Member("fog_cull_slope", "float", doc="fog culls only sea wholly below this slope from the eye (the background clouds' bottoms)"),
    Member("exposure", "float", doc="2^light.exposure: every colour output is scaled by it"),
    Member("sun_radiance", "float", doc="the sun disc's radiance over sun_color"),
    Member("sun_disc", "float", doc="cos of the sun disc's angular radius"),
    Member("weather_wrap", "float", doc="1: the weather map tiles the plane, 0: its edges go on beyond it"),
)

# the block in the one layout format of vkclouds/scene/contracts.py, by std140's rules
FRAME_BLOCK = Struct("Frame", FRAME_MEMBERS, "the per-frame uniforms", layout="std140")
FRAME_DTYPE, FRAME_OFFSETS = FRAME_BLOCK.dtype, FRAME_BLOCK.offsets
assert FRAME_DTYPE.itemsize == 1008, FRAME_DTYPE.itemsize  # a guard: a new member changes it on purpose

GLSL_BEGIN = "// generated:begin (FRAME_MEMBERS in vkclouds/scene/layouts.py; tools/compile_shaders.py writes it)\n"
GLSL_END = "// generated:end\n"


def frame_glsl_block() -> str:
    """The Frame uniform block as GLSL, between the generated markers of glsl/include/frame.glsl."""
    lines = [GLSL_BEGIN, "layout(std140, set = 0, binding = FRAME_BINDING) uniform Frame {\n"]
    for m in FRAME_MEMBERS:
        decl = f"    {m.type} {m.name}{f'[{m.count}]' if m.count > 1 else ''};"
        lines.append(f"{decl:<32}// {m.doc}\n" if m.doc else decl + "\n")
    lines += ["} frame;\n", GLSL_END]
    return "".join(lines)


def with_frame_block(text: str) -> str:
    """``text`` (frame.glsl) with its generated block rewritten from FRAME_MEMBERS."""
    head, rest = text.split(GLSL_BEGIN, 1)
    _, tail = rest.split(GLSL_END, 1)
    return head + frame_glsl_block() + tail


def sun_direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.sin(a) * math.cos(e), math.sin(e), -math.cos(a) * math.cos(e)])


def displacement_bound(clouds, spread: float = 1.0) -> float:
    """Largest distance a vertex can move: per layer |d - mean| <= spread (the volume's measured
    largest deviation from its mean, at most 1) times displacement * weight / tiling, and the
    formations' height (their field is clamped to it: glsl/include/sea.glsl)."""
    return float(sum(clouds.displacement * layer.weight / layer.tiling for layer in clouds.layers) * spread + clouds.formations)


@dataclass(frozen=True)
class FrameParams:
    """A frame's host-side decisions, made before its uniforms and written into them
    (frame_uniforms): the renderer reads these, never the uniform array back."""

    level_count: int  # sea levels drawn, the 1 m plane included
    displacement_bound: float  # m: how far a vertex can move (the culling's and the culled faces' bound)
    mirrored: bool  # the camera's axes are left-handed (a cube-map face): front faces are the sea's top
    focal_px: float  # the focal length in pixels
    frustum: tuple  # the six world-space planes (xyz the inward normal, w the distance)
    features: tuple  # each layer's features' spacing (m)


def layer_features(clouds, cells: int) -> tuple[float, ...]:
    """Each layer's features' spacing (m): the volume's ``cells`` a period, the layer's tiling."""
    across = max(clouds.tiling[0], clouds.tiling[2])
    return tuple(100.0 / (across * layer.tiling * cells) for layer in clouds.layers)


def frame_params(clouds, cells: int, camera: Camera, width: int, height: int, spread: float = 1.0) -> FrameParams:
    """The decisions of a frame of ``clouds`` (the config's section; a volume of ``cells`` a
    period and largest deviation ``spread``) seen by ``camera`` at ``width`` x ``height``."""
    args = (clouds, int(cells), camera, int(width), int(height), float(spread))
    try:
        return _frame_params(*args)
    except TypeError:  # an unhashable camera (explicit numpy axes): no cache
        return _frame_params.__wrapped__(*args)


@functools.lru_cache(maxsize=8)
def _frame_params(clouds, cells: int, camera: Camera, width: int, height: int, spread: float) -> FrameParams:
    r, up, f = camera.basis()
    handed = (r[1] * up[2] - r[2] * up[1]) * f[0] + (r[2] * up[0] - r[0] * up[2]) * f[1] + (r[0] * up[1] - r[1] * up[0]) * f[2]
    planes = frustum_planes(camera.view_projection(width / height))
    return FrameParams(
        level_count=level_count(clouds.radius, clouds.far_radius, clouds.fade_end, clouds.ring_cell),
        displacement_bound=displacement_bound(clouds, spread),
        mirrored=bool(handed > 0),  # (r x up) . f: cube-map faces are left-handed
        focal_px=float(camera.focal_px(height)),
        frustum=tuple(tuple(float(x) for x in plane) for plane in planes),
        features=layer_features(clouds, cells),
    )


def look_bits(clouds, light, weather: bool) -> int:
    """The LOOK specialisation constant (glsl/include/tiles.glsl): what of the cloudscape the
    pipelines carry, so a feature that is off costs nothing. ``weather``: a map is in use."""
    formations = clouds.formations > 0
    return (1 if clouds.aperiodic else 0) | (2 if formations else 0) | (4 if formations and light.shadows > 0 else 0) | (8 if weather else 0)


# How much the formations' valleys darken (their ambient occlusion at the lowest), and how much
# of the puffs' relief they calm there (so that the heaps stand out as a whole, glsl/include/sea.glsl)
VALLEY_OCCLUSION = 0.85
VALLEY_CALM = 0.5


def haze(fog, plane_height: float, y0: float, y1) -> np.ndarray:
    """glsl/include/fog.glsl's haze(): the mean fog density between heights y0 and y1, relative
    to the plane height's."""
    y1 = np.asarray(y1, np.float64)
    if fog.falloff <= 0:
        return np.ones_like(y1)
    a = np.clip((y0 - plane_height) / fog.falloff, -20.0, 80.0)
    b = np.clip((y1 - plane_height) / fog.falloff, -20.0, 80.0)
    dy = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(np.abs(dy) < 1e-3, np.exp(-a) * (1 - 0.5 * dy), (np.exp(-a) - np.exp(-b)) / np.where(dy == 0, 1, dy))
    return mean


FOG_CULL = 0.98  # the fog amount from which the sea is not drawn: within 0.6/255 of the fog-coloured sky there


def _smoothstep_inverse(y: float) -> float:
    t = 0.5
    for _ in range(40):
        t -= (3 * t * t - 2 * t**3 - y) / (6 * t - 6 * t * t)
    return t


_FOG_CULL_T = _smoothstep_inverse(FOG_CULL)


def fog_cull_distance(fog) -> float:
    """The fogged distance (distance x haze) from which the fog is at least FOG_CULL:
    smoothstep(start, end, x) >= FOG_CULL from x = start + t (end - start), 3t^2 - 2t^3 = FOG_CULL."""
    return float(fog.start + _FOG_CULL_T * (fog.end - fog.start))


def fog_cull_slope(cfg, eye) -> float:
    """The fog may cull only sea that lies wholly below this slope (height over distance across,
    from the eye): below the bottoms of the background clouds. They are drawn just in front of
    the far plane (glsl/background.vert), so any drawn sea hides them, however fogged; where it
    were culled, their bottoms would show instead. (+inf without background clouds.)"""
    bg = cfg.background
    if not (bg.enabled and bg.count):
        return 1e30
    # a billboard's bottom edge: background.height above the plane, 0.85 to 1.15 x
    # background.distance away, up to 0.65 x 1.3 x background.size to either side
    rise = cfg.clouds.height + bg.height - eye[1]
    return rise / (0.85 * bg.distance) if rise < 0 else rise / math.hypot(1.15 * bg.distance, 0.65 * bg.size)


def feature_size(cfg, layer) -> float:
    """Metres between the layer's Worley features across the plane (its finest axis): what the
    band limit compares with a pixel's footprint and a level's cell size."""
    return 100.0 / (max(cfg.clouds.tiling[0], cfg.clouds.tiling[2]) * layer.tiling * cfg.noise.cells[0])


def frame_uniforms(
    cfg,
    camera: Camera,
    origin,
    noise_mean: float,
    max_level: float,
    width: int | None = None,
    height: int | None = None,
    spread: float = 1.0,
    params: FrameParams | None = None,
) -> np.ndarray:
    """The Frame block for one frame, by member name (FRAME_MEMBERS), its decisions written from
    ``params`` (frame_params; made here when not given). Everything but the time
    comes from a small cache keyed on the config's sections, the camera and the size
    (still_uniforms): a capture's animation, or a viewer whose camera rests, fills one member.
    With light.time_of_day on, the light, fog and background are the hour's (scene/daylight.py)."""
    cfg = daylit(cfg)
    w = width or cfg.render.width
    h = height or cfg.render.height
    params = params or frame_params(cfg.clouds, cfg.noise.cells[0], camera, w, h, spread)
    args = (
        cfg.clouds,
        cfg.light,
        cfg.fog,
        cfg.background,
        cfg.noise.cells[0],
        float(noise_mean),
        float(max_level),
        float(spread),
        camera,
        w,
        h,
        None if origin is None else (int(origin[0]), int(origin[1])),
        params,
    )
    try:
        still = still_uniforms(*args)
    except TypeError:  # an unhashable camera (explicit numpy axes): no cache
        still = still_uniforms.__wrapped__(*args)
    # copied as bytes: numpy copies a structured scalar field by field, six times slower
    u = still.reshape(1).view(np.uint8).copy().view(FRAME_DTYPE).reshape(())
    u["time"] = cfg.render.time
    return u


@functools.lru_cache(maxsize=8)
def still_uniforms(
    c, lt, fog, bg, cells: int, noise_mean: float, max_level: float, spread: float, camera: Camera, w: int, h: int, origin, params: FrameParams
) -> np.ndarray:
    """frame_uniforms without the time: the config's part (config_uniforms), the camera's, and
    the frame's decisions (``params``)."""
    u = config_uniforms(c, lt, fog, bg, cells, noise_mean, max_level, spread).copy()
    vp = camera.view_projection(w / h)
    u["view_proj"] = vp.T  # GLSL is column-major
    u["inv_view_proj"] = np.linalg.inv(vp).T
    u["frustum"] = params.frustum
    u["camera_pos"] = camera.position
    u["level_count"] = params.level_count
    u["displacement_bound"] = params.displacement_bound
    levels = params.level_count
    origins = level_origins(camera.position[0], camera.position[2], levels, c.ring_cell)
    if origin is not None:
        origins[0] = origin
    u["rings"][:levels, :2] = origins
    u["plane_origin"] = origins[0]
    u["mirrored"] = 1.0 if params.mirrored else 0.0
    u["screen_size"] = (w, h)
    u["focal_px"] = params.focal_px
    u["fog_cull_slope"] = fog_cull_slope(_Sections(c, fog, bg), camera.position)
    u.flags.writeable = False  # shared by the frames that copy it
    return u


@dataclass(frozen=True)
class _Sections:
    """The config sections fog_cull_slope reads, for a caller that has them apart."""

    clouds: object
    fog: object
    background: object


@functools.lru_cache(maxsize=32)
def config_uniforms(c, lt, fog, bg, cells: int, noise_mean: float, max_level: float, spread: float) -> np.ndarray:
    """The members the config decides (the sections are frozen, hashable dataclasses); a frame
    copies this and adds the camera's (frame_uniforms)."""
    u = np.zeros((), FRAME_DTYPE)
    for i, (layer, feature) in enumerate(zip(c.layers, layer_features(c, cells), strict=True)):
        u["layers"][i] = (layer.tiling, c.displacement * layer.weight, c.bump, feature)
    levels = level_count(c.radius, c.far_radius, c.fade_end, c.ring_cell)
    for i in range(levels):
        # the doublings to the next level's cell (the plane's to the first ring's, a ring's one; none for the last)
        steps = 0.0 if i == levels - 1 else (math.log2(c.ring_cell) if i == 0 else 1.0)
        u["rings"][i] = (0.0, 0.0, level_cell(i, c.ring_cell), steps)
    for i in range(MAX_LAYERS + 1):  # the layers', then the coverage field's, turn and offset
        turn = math.radians(c.rotation + c.twist * i)
        u["layer_warp"][i] = (math.cos(turn), math.sin(turn), (0.618034 * i) % 1.0, (0.414214 * i) % 1.0)
    u["coverage"] = (1.0 / c.coverage_scale, c.coverage, c.clearings, 0.12)
    u["fields"] = (VALLEY_CALM if c.formations > 0 else 0.0, 0.0, 1.0 / c.formation_scale, c.formations)
    u["shadows"] = (lt.shadows, lt.shadow_softness, VALLEY_OCCLUSION if c.formations > 0 else 0.0, c.formation_scale / cells)
    u["weather"] = (c.weather_origin[0], c.weather_origin[1], 1.0 / c.weather_extent[0], 1.0 / c.weather_extent[1])
    u["weather_wrap"] = 1.0 if c.weather_wrap == "tile" else 0.0
    u["beyond_cell"] = level_cell(levels, c.ring_cell)
    half = plane_half(c.radius, c.ring_cell)
    u["morph_start"], u["morph_end"] = morph_band(ring_half(half, c.ring_cell))
    u["plane_height"] = c.height
    u["plane_half"] = half
    u["band_px"] = c.band_px
    u["fog_falloff"] = fog.falloff
    u["edge_px"] = c.edge_px
    u["max_level"] = min(c.max_level, max_level)
    u["fade_start"] = c.fade_start * c.far_radius
    u["fade_end"] = c.fade_end * c.far_radius
    u["tiling"] = c.tiling
    u["noise_mean"] = noise_mean
    u["scroll"] = c.scroll
    u["noise_spread"] = spread
    u["sun_dir"] = sun_direction(lt.sun_elevation, lt.sun_azimuth)
    u["wrap"] = lt.wrap
    u["sun_color"] = srgb_to_linear(lt.sun_color) * lt.sun_intensity
    u["ambient"] = lt.ambient
    u["sky_ambient"] = srgb_to_linear(lt.sky_ambient)
    u["bounce_ambient"] = srgb_to_linear(lt.bounce_ambient)
    u["albedo"] = srgb_to_linear(lt.albedo)
    u["fog_color"] = srgb_to_linear(fog.color)
    u["fog_start"], u["fog_end"], u["fog_band"] = fog.start, fog.end, fog.band
    u["fog_clouds"] = 1.0 if fog.clouds else 0.0
    u["fog_cull"] = fog_cull_distance(fog)
    u["sky_zenith"] = srgb_to_linear(lt.sky_zenith)
    u["sky_horizon"] = srgb_to_linear(lt.sky_horizon)
    u["exposure"] = 2.0**lt.exposure
    u["sun_radiance"] = lt.sun_radiance
    u["sun_disc"] = math.cos(math.radians(lt.sun_size / 2))
    u["bg_distance"], u["bg_height"], u["bg_size"] = bg.distance, bg.height, bg.size
    u["bg_count"] = bg.count if bg.enabled else 0
    u["bg_coverage"], u["bg_transmission"], u["bg_phase_g"], u["bg_silver"] = bg.coverage, bg.transmission, bg.phase_g, bg.silver
    u["bg_azimuth"] = math.radians(bg.azimuth)
    u["bg_seed"] = bg.seed % 1024
    u["bg_color"] = srgb_to_linear(bg.color)
    u.setflags(write=False)
    return u
