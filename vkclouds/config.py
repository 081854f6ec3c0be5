"""Every render parameter in one validated, frozen configuration shared by capture and viewer.

Each field is declared once with ``param()`` (vkclouds/schema.py): type, default, range or
choices, unit, doc and the frame-uniform member it feeds. ``Config.validate()``, ``--set``
(``apply_overrides``), presets (vkclouds/presets), `vkclouds params`, the README key table and
the viewer's tuning limits are all derived from those declarations; the few rules that tie two
fields together are in ``CROSS_RULES``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from vkclouds.errors import ConfigError
from vkclouds.meshfiles import MAX_TRIANGLES, check_mesh_file, load_mesh_file
from vkclouds.noise_params import NoiseParams, default_format
from vkclouds.schema import Spec, check, check_dataclass, coerce_text, coerce_toml, fmt_num, param, range_text, specs, unknown_key

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Layer:
    """One displacement layer: noise tiling factor and weight (the seed's ``tile``)."""

    tiling: float = param(1.0, 0.05, 64.0, doc="noise tiling factor of the layer (the seed's tile)", uniform="layers[i].x")
    weight: float = param(1.0, 0.0, 10.0, doc="share of clouds.displacement the layer moves", uniform="layers[i].y")


@dataclass(frozen=True)
class CameraConfig:
    position: Vec3 = param((0.0, 13.0, 0.0), -1e6, 1e6, unit="m", doc="camera position", uniform="camera_pos")
    look_at: Vec3 | None = param(
        (0.0, 3.0, -45.0), -1e6, 1e6, kind="optvec3", unit="m", doc="point the camera looks at; none: use camera.yaw and camera.pitch"
    )
    yaw: float = param(0.0, -3600.0, 3600.0, unit="deg", doc="heading: 0 looks down -z, positive turns right (without look_at)")
    pitch: float = param(-12.0, -89.9, 89.9, unit="deg", doc="negative looks down (without look_at)")
    fov: float = param(60.0, 5.0, 150.0, unit="deg", doc="vertical field of view")
    near: float = param(0.1, 1e-3, 100.0, unit="m", doc="near clip plane")
    far: float = param(2000.0, 0.002, 1e6, unit="m", doc="far clip plane (at least twice near)")


@dataclass(frozen=True)
class CloudConfig:
    ITEM = {"layers": Layer}

    radius: float = param(
        48.0,
        10.0,
        400.0,
        unit="m",
        doc="half side of the tessellated square of 1 x 1 m patches around the camera (rounded up to a multiple of "
        "clouds.ring_cell, at least five of them); each ring beyond it is twice as large, in cells of doubling size",
        uniform="plane_half",
    )
    ring_cell: int = param(
        4,
        choices=(2, 4),
        unit="m",
        doc="cell size of the first ring beyond clouds.radius, doubling ring by ring: 4 draws a quarter of the 2 m "
        "rings' triangles, and its first ring's geometry carries puffs 12 m apart and more (finer ones fade out "
        "of it by 6 m, drawn by the light alone); 2 carries the relief as the 1 m plane does (for a GPU, or a "
        "smaller clouds.radius)",
        uniform="rings",
    )
    far_radius: float = param(
        4000.0,
        10.0,
        1e5,
        unit="m",
        doc="the sea reaches this far: rings of doubling cell size beyond clouds.radius (equal to it: no rings)",
        uniform="rings",
    )
    height: float = param(0.0, -1e4, 1e4, unit="m", doc="plane height (world y)", uniform="plane_height")
    displacement: float = param(
        16.0, 0.0, 100.0, unit="m", doc="how far the noise moves the surface up and down (the seed's _Displacement)", uniform="layers[i].y"
    )
    bump: float = param(16.0, 0.0, 100.0, doc="how far the noise bends the normals (the seed's _BumpIntensity)", uniform="layers[i].z")
    tiling: Vec3 = param((1.6, 1.6, 1.6), 1e-3, 1000.0, unit="1/100 m", doc="noise periods per 100 m (the seed's _Tiling1)", uniform="tiling")
    scroll: Vec3 = param((0.004, 0.010, 0.002), -10.0, 10.0, unit="1/s", doc="noise scroll per second (the seed's _Tiling2)", uniform="scroll")
    layers: tuple[Layer, ...] = param(
        (Layer(1.0, 1.0), Layer(2.7, 0.55)),
        kind="layers",
        doc="1 to 4 noise layers, tiling:weight each (a specialisation constant: the count)",
        uniform="layers",
    )
    rotation: float = param(
        23.0, -360.0, 360.0, unit="deg", doc="the first noise layer's turn against the world's axes (no period along x or z)", uniform="layer_warp"
    )
    twist: float = param(
        47.0,
        -360.0,
        360.0,
        unit="deg",
        doc="each further layer turned this much more than the one before, and offset, so no two layers' periods line up",
        uniform="layer_warp",
    )
    coverage: float = param(0.7, 0.0, 1.0, doc="how far the coverage field calms the sea in its clearings (0: no coverage field)", uniform="coverage")
    coverage_scale: float = param(
        2400.0, 50.0, 1e5, unit="m", doc="period of the coverage field (its clearings are about a sixth of it across)", uniform="coverage"
    )
    clearings: float = param(
        0.3, 0.0, 1.0, doc="how much of the coverage field's range opens into clearings (0: none, 1: most of the sea)", uniform="coverage"
    )
    aperiodic: bool = param(
        False,
        doc="hex-tile every layer's and the coverage's lookup (each hexagon of the volume turned and shifted at random, "
        "blended keeping the noise's mean and variance), so no period repeats in any direction from any height; "
        "up to three taps a lookup (off by default: on lavapipe it costs about two thirds of the frame, benchmarks/README.md)",
        uniform="fields",
    )
    formations: float = param(
        40.0,
        0.0,
        500.0,
        unit="m",
        doc="how deep the formations' valleys sink below their heaps, the puffs riding on them (0: the seed's carpet)",
        uniform="fields",
    )
    formation_scale: float = param(
        2500.0, 50.0, 1e5, unit="m", doc="period of the formations' field (the heaps are about an eighth of it across)", uniform="fields"
    )
    weather_map: str = param(
        "",
        doc="a painted weather map (PNG, TIFF or EXR, 8 or 16 bit; grey, RGB or RGBA): red (or grey) where there are "
        "clouds, green (or grey) how deep the formations' valleys sink; empty: clouds everywhere (relative paths: from the preset's folder)",
        uniform="weather",
    )
    weather_origin: tuple[float, float] = param(
        (-2000.0, -2000.0),
        -1e7,
        1e7,
        kind="vec2",
        unit="m",
        doc="world x, z of the weather map's first texel corner (its top left)",
        uniform="weather",
    )
    weather_extent: tuple[float, float] = param(
        (4000.0, 4000.0), 1.0, 1e7, kind="vec2", unit="m", doc="metres the weather map covers along x and z", uniform="weather"
    )
    weather_wrap: str = param(
        "clamp", choices=("clamp", "tile"), doc="beyond the map: its edge texels go on (clamp) or it repeats (tile)", uniform="weather_wrap"
    )
    edge_px: float = param(36.0, 1.0, 1000.0, unit="px", doc="tessellation target: projected edge length", uniform="edge_px")
    max_level: float = param(64.0, 1.0, 64.0, doc="tessellation level cap (also the device's maxTessellationGenerationLevel)", uniform="max_level")
    fade_start: float = param(0.70, 0.0, 1.0, unit="x far_radius", doc="where the sea starts fading into the fog", uniform="fade_start")
    fade_end: float = param(0.92, 0.0, 1.0, unit="x far_radius", doc="where the sea has faded into the fog (at least fade_start)", uniform="fade_end")
    band_px: float = param(
        2.0,
        0.25,
        64.0,
        unit="px",
        doc="a noise layer fades to its mean where its features project below this, or where a level's cells "
        "are too coarse to carry them (no shimmer far away)",
        uniform="band_px",
    )


@dataclass(frozen=True)
class LightConfig:
    sun_elevation: float = param(30.0, -90.0, 90.0, unit="deg", doc="sun height above the horizon", uniform="sun_dir")
    sun_azimuth: float = param(-60.0, -3600.0, 3600.0, unit="deg", doc="sun direction from -z, positive right", uniform="sun_dir")
    sun_color: Vec3 = param((1.0, 0.96, 0.88), kind="color", doc="sun colour (sRGB)", uniform="sun_color")
    sun_intensity: float = param(0.85, 0.0, 100.0, doc="sun strength", uniform="sun_color")
    wrap: float = param(0.6, 0.0, 1.0, doc="wrapped diffuse: 0 Lambert, 1 half-Lambert", uniform="wrap")
    albedo: Vec3 = param((1.0, 1.0, 1.0), kind="color", doc="cloud albedo (sRGB)", uniform="albedo")
    sky_ambient: Vec3 = param((0.62, 0.76, 0.98), kind="color", doc="ambient light from above (sRGB)", uniform="sky_ambient")
    bounce_ambient: Vec3 = param((0.78, 0.74, 0.86), kind="color", doc="ambient light from below, cloud bounce (sRGB)", uniform="bounce_ambient")
    ambient: float = param(0.42, 0.0, 10.0, doc="ambient strength", uniform="ambient")
    sky_zenith: Vec3 = param((0.20, 0.45, 0.90), kind="color", doc="sky colour overhead (sRGB)", uniform="sky_zenith")
    sky_horizon: Vec3 = param((0.70, 0.84, 0.98), kind="color", doc="sky colour at the horizon (sRGB)", uniform="sky_horizon")
    shadows: float = param(
        0.0,
        0.0,
        1.0,
        doc="how dark the formations' shadows on each other are (a short march towards the sun over their heights; 0: none)",
        uniform="shadows",
    )
    shadow_softness: float = param(
        0.15,
        0.01,
        2.0,
        doc="the shadows' penumbra: the slope above the sun's at which a heap stops shading (soft at larger values)",
        uniform="shadows",
    )
    exposure: float = param(
        0.0,
        -20.0,
        20.0,
        unit="EV",
        doc="exposure compensation in stops: every colour is scaled by 2^exposure (HDR and 8-bit outputs)",
        uniform="exposure",
    )
    sun_radiance: float = param(
        5000.0,
        0.0,
        60000.0,
        doc="radiance of the sun's disc in units of the sun's colour x intensity: HDR outputs hold it, 8-bit ones clip it to white",
        uniform="sun_radiance",
    )
    sun_size: float = param(1.0, 0.05, 20.0, unit="deg", doc="angular diameter of the sun's disc", uniform="sun_disc")
    time_of_day: float = param(
        -1.0,
        -1.0,
        1e6,
        unit="h",
        doc="-1: off (the light, fog and background as given); else the hour drives the sun (and the moon at night) "
        "and the colours through the [[day]] keys (vkclouds/scene/daylight.py)",
        uniform="sun_dir",
    )
    day_speed: float = param(
        0.0, -1000.0, 1000.0, unit="h/s", doc="hours of the day cycle per second of render.time (animates time_of_day)", uniform="sun_dir"
    )
    latitude: float = param(45.0, -89.0, 89.0, unit="deg", doc="where on Earth the day is: the sun's path with time_of_day", uniform="sun_dir")
    declination: float = param(
        0.0, -23.44, 23.44, unit="deg", doc="the sun's declination (0: an equinox, 23.44: midsummer in the north)", uniform="sun_dir"
    )
    north: float = param(
        180.0, -3600.0, 3600.0, unit="deg", doc="the azimuth of north (from -z, positive right): 180 puts the noon sun ahead", uniform="sun_dir"
    )


@dataclass(frozen=True)
class FogConfig:
    color: Vec3 = param((0.84, 0.90, 0.98), kind="color", doc="the solid fog colour (sRGB)", uniform="fog_color")
    start: float = param(25.0, 0.0, 1e5, unit="m", doc="fog starts this far from the camera", uniform="fog_start")
    end: float = param(900.0, 1e-3, 1e6, unit="m", doc="fog is solid this far from the camera (beyond start)", uniform="fog_end")
    band: float = param(3.0, 0.01, 100.0, unit="m", doc="world geometry fades to fog over this band below the cloud surface", uniform="fog_band")
    clouds: bool = param(True, doc="estimate the cloud surface beyond the mesh from the noise (glsl/include/fog.glsl)", uniform="fog_clouds")
    falloff: float = param(
        150.0,
        0.0,
        1e5,
        unit="m",
        doc="the haze thins with height above the cloud plane over this scale, so the sea stays visible from "
        "high above (0: the same density at every height)",
        uniform="fog_falloff",
    )


@dataclass(frozen=True)
class BackgroundConfig:
    """Distant noise-shaped cloud billboards around the horizon, lit through by the sun."""

    enabled: bool = param(True, doc="draw the background clouds", uniform="bg_count")
    count: int = param(12, 0, 64, doc="billboards on the ring", uniform="bg_count")
    distance: float = param(900.0, 50.0, 1e6, unit="m", doc="ring radius around the camera (at most 0.95 x camera.far)", uniform="bg_distance")
    height: float = param(-40.0, -1000.0, 5000.0, unit="m", doc="base height relative to the plane", uniform="bg_height")
    size: float = param(260.0, 1.0, 5000.0, unit="m", doc="billboard width (height is half of it)", uniform="bg_size")
    azimuth: float = param(0.0, -3600.0, 3600.0, unit="deg", doc="where the first one stands (0 = -z), the rest evenly around", uniform="bg_azimuth")
    seed: int = param(1, 0, 2**31 - 1, doc="shape seed", uniform="bg_seed")
    coverage: float = param(0.55, 0.0, 1.0, doc="how much of each billboard is cloud", uniform="bg_coverage")
    color: Vec3 = param((0.97, 0.97, 1.0), kind="color", doc="background cloud colour (sRGB)", uniform="bg_color")
    transmission: float = param(1.2, 0.0, 10.0, doc="sun light through thin cloud, towards the sun", uniform="bg_transmission")
    phase_g: float = param(0.6, 0.0, 0.95, doc="Henyey-Greenstein forward scattering", uniform="bg_phase_g")
    silver: float = param(1.6, 0.0, 10.0, doc="extra brightness of back-lit edges", uniform="bg_silver")


OBJECT_KINDS = ("box", "cylinder", "sphere", "puff", "island", "torus", "mesh")
MATERIALS = ("solid", "cloud")


@dataclass(frozen=True)
class WorldObject:
    """A mesh placed in the world: a box (size = x, y, z extents), cylinder (size = diameter,
    height, unused), sphere (size = diameter, unused, unused), one of the cloud shapes puff,
    island and torus (size = x, y, z extents of the unit shape), or a glTF/OBJ file (kind =
    "mesh", path); position is the bottom centre (the centre for a sphere and a torus, the file's
    origin for a mesh). Any kind is then scaled, rotated and moved, and drawn ``solid`` (its
    colour, lit) or as ``cloud`` (displaced and lit like the sea: vkclouds/scene/meshes.py)."""

    kind: str = param("box", choices=OBJECT_KINDS, doc="box, cylinder, sphere, puff, island, torus, or mesh (a glTF/OBJ file)")
    position: Vec3 = param((0.0, 0.0, 0.0), -1e6, 1e6, unit="m", doc="bottom centre (a sphere's and a torus's centre, a mesh's origin)")
    size: Vec3 = param(
        (1.0, 1.0, 1.0), 0.01, 10000.0, unit="m", doc="box, puff, island, torus: x, y, z; cylinder: diameter, height; sphere: diameter"
    )
    color: Vec3 = param((0.8, 0.8, 0.8), kind="color", doc="colour (sRGB) of a solid object")
    path: str = param("", doc="kind = mesh: the .glb, .gltf or .obj file (relative to the preset file)")
    rotation: Vec3 = param((0.0, 0.0, 0.0), -3600.0, 3600.0, unit="deg", doc="rotation about x, then y, then z")
    scale: Vec3 = param((1.0, 1.0, 1.0), -1e4, 1e4, doc="scale along x, y, z (after size; negative mirrors)")
    material: str = param("solid", choices=MATERIALS, doc="solid: its colour, lit; cloud: displaced and lit like the cloud sea")
    normals: str = param(
        "welded", choices=("welded", "mesh"), doc="the cloud material's displacement frame: welded by position (seamless) or the file's own normals"
    )
    displacement: float = param(1.0, 0.0, 10.0, doc="the cloud material's share of clouds.displacement")


MAX_OBJECTS = 256


@dataclass(frozen=True)
class Bookmark:
    """A named view ([[bookmarks]] in a preset; the viewer's panel adds them, `capture
    --bookmark NAME` renders one): the camera's position, heading and pitch, and the time."""

    name: str = param("view", doc="its name (capture --bookmark NAME)")
    position: Vec3 = param((0.0, 13.0, 0.0), -1e6, 1e6, unit="m", doc="camera position")
    yaw: float = param(0.0, -3600.0, 3600.0, unit="deg", doc="heading: 0 looks down -z, positive turns right")
    pitch: float = param(-12.0, -89.9, 89.9, unit="deg", doc="negative looks down")
    time: float = param(0.0, -1e6, 1e6, unit="s", doc="the time of the view")


MAX_BOOKMARKS = 64


@dataclass(frozen=True)
class DayKey:
    """One colour key of the day cycle ([[day]] in a preset): at ``hour``, these colours; between
    keys they blend linearly in linear light, round the clock. ``sun_*`` are the moon's at night
    (while the sun is below the horizon the light comes from the moon, opposite the sun)."""

    hour: float = param(12.0, 0.0, 24.0, unit="h", doc="the hour of the key")
    sun_color: Vec3 = param((1.0, 0.96, 0.88), kind="color", doc="sun (or moon) colour (sRGB)")
    sun_intensity: float = param(0.85, 0.0, 100.0, doc="sun (or moon) strength")
    sun_radiance: float = param(5000.0, 0.0, 60000.0, doc="the disc's radiance over its colour x intensity")
    sky_zenith: Vec3 = param((0.20, 0.45, 0.90), kind="color", doc="sky colour overhead (sRGB)")
    sky_horizon: Vec3 = param((0.70, 0.84, 0.98), kind="color", doc="sky colour at the horizon (sRGB)")
    sky_ambient: Vec3 = param((0.62, 0.76, 0.98), kind="color", doc="ambient light from above (sRGB)")
    bounce_ambient: Vec3 = param((0.78, 0.74, 0.86), kind="color", doc="ambient light from below (sRGB)")
    ambient: float = param(0.42, 0.0, 10.0, doc="ambient strength")
    albedo: Vec3 = param((1.0, 1.0, 1.0), kind="color", doc="cloud albedo (sRGB)")
    fog_color: Vec3 = param((0.84, 0.90, 0.98), kind="color", doc="fog colour (sRGB)")
    bg_color: Vec3 = param((0.97, 0.97, 1.0), kind="color", doc="background cloud colour (sRGB)")


def _night(hour):
    return DayKey(
        hour,
        (0.66, 0.74, 1.0),
        0.16,
        60.0,
        (0.015, 0.025, 0.07),
        (0.06, 0.08, 0.16),
        (0.22, 0.27, 0.48),
        (0.16, 0.18, 0.30),
        0.2,
        (0.86, 0.9, 1.0),
        (0.07, 0.09, 0.17),
        (0.30, 0.34, 0.48),
    )


def _day(hour):
    return DayKey(hour)


# night, dawn, day, dusk, night: the default keys a preset's [[day]] replaces
DEFAULT_DAY = (
    _night(0.0),
    _night(4.75),
    DayKey(
        6.25,
        (1.0, 0.62, 0.40),
        0.95,
        3000.0,
        (0.30, 0.36, 0.62),
        (0.98, 0.70, 0.55),
        (0.60, 0.56, 0.78),
        (0.85, 0.62, 0.60),
        0.42,
        (1.0, 0.95, 0.93),
        (0.92, 0.72, 0.66),
        (1.0, 0.84, 0.76),
    ),
    _day(9.0),
    _day(15.0),
    DayKey(
        17.75,
        (1.0, 0.62, 0.36),
        1.05,
        3000.0,
        (0.22, 0.24, 0.52),
        (0.98, 0.62, 0.46),
        (0.56, 0.50, 0.78),
        (0.82, 0.55, 0.58),
        0.45,
        (1.0, 0.93, 0.92),
        (0.93, 0.63, 0.55),
        (1.0, 0.80, 0.72),
    ),
    _night(19.25),
)
MAX_DAY_KEYS = 64


@dataclass(frozen=True)
class RenderConfig:
    width: int = param(1280, 1, 65536, unit="px", doc="image width (also at most the device's maxImageDimension2D)", uniform="screen_size")
    height: int = param(720, 1, 65536, unit="px", doc="image height (also at most the device's maxImageDimension2D)", uniform="screen_size")
    msaa: int = param(4, choices=(1, 4), unit="samples", doc="samples per pixel")
    shading: str = param(
        "auto",
        choices=("auto", "forward", "deferred"),
        doc="how the sea is lit: 'forward' lights each fragment as it is drawn; 'deferred' writes its surface in the geometry pass and "
        "lights each pixel once in a pass of its own (the same picture, docs/ARCHITECTURE.md; slower on lavapipe: benchmarks/README.md); "
        "'auto': forward",
    )
    time: float = param(0.0, -1e6, 1e6, unit="s", doc="animation time", uniform="time")
    view: str = param(
        "",
        doc="an OpenColorIO view for 8-bit outputs, e.g. 'ACES 2.0 - SDR 100 nits (Rec.709)' (empty: standard sRGB, no transform; "
        "vkclouds/display.py)",
    )
    display: str = param("", doc="the OpenColorIO display of render.view (empty: the config's default display)")
    ocio_config: str = param(
        "", doc="an OpenColorIO config file for render.view (empty: $OCIO, else OCIO's built-in CG config; in a preset, relative to the preset file)"
    )


SECTIONS = ("noise", "clouds", "light", "fog", "camera", "render", "background")
SECTION_TYPES = {
    "noise": NoiseParams,
    "clouds": CloudConfig,
    "light": LightConfig,
    "fog": FogConfig,
    "camera": CameraConfig,
    "render": RenderConfig,
    "background": BackgroundConfig,
}


@dataclass(frozen=True)
class Config:
    noise: NoiseParams = field(default_factory=NoiseParams)
    clouds: CloudConfig = field(default_factory=CloudConfig)
    light: LightConfig = field(default_factory=LightConfig)
    fog: FogConfig = field(default_factory=FogConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    background: BackgroundConfig = field(default_factory=BackgroundConfig)
    objects: tuple[WorldObject, ...] = ()
    day: tuple[DayKey, ...] = DEFAULT_DAY
    bookmarks: tuple[Bookmark, ...] = ()

    def validate(self, max_dimension: int | None = None) -> Config:
        """ConfigError naming the first bad field: its type, finiteness and range from the schema,
        then the rules that tie fields together and the device's image limit. A Config is frozen,
        so what it passed once holds: a validated config passed down is checked once (only the
        device's limit, which depends on the caller, every time)."""
        if not self.__dict__.get("_checked"):
            self.noise.validate()
            for sec in SECTIONS[1:]:
                _check_once(sec, getattr(self, sec))
            _check_items(self)
            for rule in CROSS_RULES:
                rule(self)
            object.__setattr__(self, "_checked", True)
        limit = max_dimension or 16384
        for name in ("width", "height"):
            v = getattr(self.render, name)
            if v > limit:
                raise ConfigError(f"render.{name} must be an integer from 1 to {limit} (maxImageDimension2D), got {v!r}")
        return self


def _check_list(name: str, items, kind, what: str, lo: int, hi: int, count: str) -> None:
    """A list section (objects, day keys, bookmarks): a tuple of ``lo`` to ``hi`` ``kind``
    items, each checked once."""
    if not isinstance(items, tuple) or not lo <= len(items) <= hi:
        raise ConfigError(f"{name}: {count}, got {len(items) if isinstance(items, tuple) else items!r}")
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise ConfigError(f"{name}[{i}] must be {what}, got {item!r}")
        _check_once(f"{name}[{i}]", item)


def _check_items(cfg) -> None:
    """The list sections: the world objects, the [[day]] keys (no two at one hour) and the
    bookmarks (each a name of its own)."""
    _check_list("objects", cfg.objects, WorldObject, "a world object", 0, MAX_OBJECTS, f"at most {MAX_OBJECTS}")
    _check_list("day", cfg.day, DayKey, "a day key", 1, MAX_DAY_KEYS, f"1 to {MAX_DAY_KEYS} keys ([[day]] tables)")
    _check_list("bookmarks", cfg.bookmarks, Bookmark, "a bookmark", 0, MAX_BOOKMARKS, f"at most {MAX_BOOKMARKS}")
    names = []
    for i, b in enumerate(cfg.bookmarks):
        if not b.name.strip() or b.name in names:
            raise ConfigError(f"bookmarks[{i}].name must be a name of its own, got {b.name!r}")
        names.append(b.name)
    hours = sorted(k.hour % 24.0 for k in cfg.day)
    if len(set(hours)) != len(hours):
        raise ConfigError(f"day: two keys at the same hour ({', '.join(f'{h:g}' for h in hours)}); 0 and 24 are the same hour")


def _check_once(path: str, section) -> None:
    """The schema's checks of one frozen section, once: configs made from a checked one by
    dataclasses.replace share its unchanged sections, which need no second look."""
    if not section.__dict__.get("_checked"):
        check_dataclass(path, section)
        object.__setattr__(section, "_checked", True)


def _layers_count(cfg: Config) -> None:
    if not 1 <= len(cfg.clouds.layers) <= 4:
        raise ConfigError(f"clouds.layers must hold 1 to 4 layers, got {len(cfg.clouds.layers)}")


def _fade(cfg: Config) -> None:
    c = cfg.clouds
    if c.fade_end < c.fade_start:
        raise ConfigError(f"clouds.fade_end must be a number from {fmt_num(c.fade_start)} (clouds.fade_start) to 1, got {c.fade_end!r}")
    if c.far_radius < c.radius:
        raise ConfigError(f"clouds.far_radius must be a number from {fmt_num(c.radius)} (clouds.radius) to 1e+05, got {c.far_radius!r}")


def _clip(cfg: Config) -> None:
    cam = cfg.camera
    if cam.far < cam.near * 2:
        raise ConfigError(f"camera.far must be a number from {fmt_num(cam.near * 2)} (2 x camera.near) to 1e+06, got {cam.far!r}")
    if cam.look_at is not None and all(abs(a - b) < 1e-6 for a, b in zip(cam.look_at, cam.position, strict=True)):
        raise ConfigError("camera.look_at must differ from camera.position")


def _fog(cfg: Config) -> None:
    if cfg.fog.end <= cfg.fog.start:
        raise ConfigError(f"fog.end must be a number above fog.start ({fmt_num(cfg.fog.start)}), got {cfg.fog.end!r}")


def _background(cfg: Config) -> None:
    far = cfg.camera.far * 0.95
    if cfg.background.distance > far:
        raise ConfigError(f"background.distance must be a number from 50 to {fmt_num(far)} (0.95 x camera.far), got {cfg.background.distance!r}")


def _time_of_day(cfg: Config) -> None:
    t = cfg.light.time_of_day
    if t != -1.0 and t < 0.0:  # -1 alone is "off": -0.5 is neither off nor an hour
        raise ConfigError(f"light.time_of_day must be -1 (off) or an hour from 0 (24 and beyond: the days after), got {t!r}")


def _meshes(cfg: Config) -> None:
    """Every mesh object names a file that can be read, its scale is not flat, and all meshes
    together stay within the triangle budget (read from the files' headers, before anything is
    loaded); then each is loaded (once: the load is cached) and must hold a triangle with an
    area, so a broken mesh is refused before any GPU work."""

    left = MAX_TRIANGLES
    for i, o in enumerate(cfg.objects):
        if min(abs(v) for v in o.scale) < 1e-4:
            raise ConfigError(f"objects[{i}].scale must not be 0 along any axis, got {list(o.scale)}")
        if o.kind != "mesh":
            if o.path:
                raise ConfigError(f'objects[{i}].path is for kind = "mesh", not {o.kind!r}')
            continue
        if not o.path:
            raise ConfigError(f'objects[{i}]: kind = "mesh" needs a path (a .glb, .gltf or .obj file)')
        try:
            left -= check_mesh_file(Path(o.path), left)
            load_mesh_file(Path(o.path))
        except ConfigError as exc:
            raise ConfigError(f"objects[{i}]: {exc}") from None


CROSS_RULES = (_layers_count, _fade, _clip, _fog, _background, _time_of_day, _meshes)


# ---------------------------------------------------------------- the schema as a table
def schema() -> list[tuple[str, Spec, object]]:
    """(section.key, Spec, default) of every parameter, in declaration order."""
    return [(f"{sec}.{name}", spec, default) for sec in SECTIONS for name, spec, default in specs(SECTION_TYPES[sec]) if spec.tunable]


def spec_of(key: str) -> Spec:
    for k, spec, _ in schema():
        if k == key:
            return spec
    raise KeyError(key)


def all_keys(cfg: Config | None = None) -> list[str]:
    return [k for k, _, _ in schema()]


def show_default(spec: Spec, default) -> str:
    if spec.kind == "layers":
        return ",".join(f"{fmt_num(x.tiling)}:{fmt_num(x.weight)}" for x in default)
    if isinstance(default, tuple):
        return ",".join(fmt_num(x) for x in default)
    if default is None:
        return "none"
    if isinstance(default, bool):
        return "true" if default else "false"
    return fmt_num(default) if isinstance(default, (int, float)) else str(default)


def schema_rows() -> list[dict]:
    """One row per parameter for `vkclouds params` and the README table."""
    rows = []
    for key, spec, default in schema():
        kind = {"optvec3": "vec3 or none", "color": "sRGB vec3", "cells": "int list", "layers": "tiling:weight list"}.get(spec.kind, spec.kind)
        rows.append(
            {
                "key": key,
                "type": kind,
                "default": show_default(spec, default),
                "range": range_text(spec),
                "unit": spec.unit,
                "doc": spec.doc,
                "uniform": spec.uniform,
            }
        )
    return rows


def params_markdown() -> str:
    """The README's parameter table (README.md holds it between the params markers)."""
    lines = ["| key | type | default | range | unit | what it does |", "| --- | --- | --- | --- | --- | --- |"]
    for r in schema_rows():
        lines.append(f"| `{r['key']}` | {r['type']} | `{r['default']}` | {r['range']} | {r['unit']} | {r['doc']} |")
    return "\n".join(lines) + "\n"


def tuning_limits(key: str) -> tuple[float, float]:
    """(lo, hi) of a parameter, for the viewer's tuning keys."""
    spec = spec_of(key)
    return spec.lo, spec.hi


def tuning_limits_of(cls, name: str) -> tuple[float, float]:
    """(lo, hi) of a field of a nested schema dataclass (Layer.tiling...)."""
    spec = next(s for n, s, _ in specs(cls) if n == name)
    return spec.lo, spec.hi


# ---------------------------------------------------------------- one parser for --set and presets
def set_value(cfg: Config, key: str, raw, *, text: bool) -> Config:
    """``cfg`` with ``key`` set from ``raw``: text from ``--set`` or a TOML value (``text=False``);
    checked against the schema (ConfigError naming the key; an unknown key gets the closest)."""
    keys = all_keys()
    if key not in keys:
        raise ConfigError(unknown_key(key, keys))
    sec, name = key.split(".", 1)
    group = getattr(cfg, sec)
    spec = spec_of(key)
    item = getattr(type(group), "ITEM", {}).get(name)
    value = coerce_text(key, spec, raw, item) if text else coerce_toml(key, spec, raw, item)
    check(key, spec, value)
    try:
        group = replace(group, **{name: value})
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{key}: {exc}") from None
    return replace(cfg, **{sec: group})


def resolve(
    cfg: Config,
    *,
    overrides=(),
    width=None,
    height=None,
    msaa=None,
    time=None,
    position=None,
    look_at=None,
    yaw=None,
    pitch=None,
    fov=None,
    seed=None,
) -> Config:
    """The one config boundary of the CLI and the API: a preset's config (``cfg``) with the values
    a caller gave (None: the preset's), then ``overrides`` ((key, value, text) triples: --set's
    text or the API's typed values) in order, validated once. A camera given look_at drops
    yaw/pitch and the other way round."""
    cam, ren = cfg.camera, cfg.render
    if position is not None:
        cam = replace(cam, position=tuple(position))
    if look_at is not None and (yaw is not None or pitch is not None):
        raise ConfigError("give either look_at (--look-at) or yaw/pitch, not both")
    if look_at is not None:
        cam = replace(cam, look_at=tuple(look_at))
    if yaw is not None or pitch is not None:
        cam = replace(cam, look_at=None, yaw=cam.yaw if yaw is None else yaw, pitch=cam.pitch if pitch is None else pitch)
    if fov is not None:
        cam = replace(cam, fov=fov)
    given = {"width": width, "height": height, "msaa": msaa, "time": time}
    ren = replace(ren, **{k: v for k, v in given.items() if v is not None})
    cfg = replace(cfg, camera=cam, render=ren)
    if seed is not None:
        cfg = replace(cfg, noise=replace(cfg.noise, seed=seed))
    for key, value, text in overrides:
        cfg = set_value(cfg, key, value, text=text)
    return cfg.validate()


def parse_set_item(item: str) -> tuple[str, str]:
    """One ``--set KEY=VALUE`` item as (key, text) (ConfigError for a malformed or unknown one)."""
    if "=" not in item:
        raise ConfigError(f"--set wants key=value (e.g. clouds.displacement=4), got {item!r}")
    key, value = item.split("=", 1)
    key = key.strip()
    keys = all_keys()
    if key not in keys:
        raise ConfigError(f"--set: {unknown_key(key, keys)}")
    return key, value


def set_items(items: list[str]) -> list[tuple[str, str, bool]]:
    """--set KEY=VALUE items as resolve()'s overrides."""
    return [(*parse_set_item(item), True) for item in items]


def apply_overrides(cfg: Config, items: list[str]) -> Config:
    """What ``--set KEY=VALUE`` does, for each item in order."""
    for item in items:
        key, value = parse_set_item(item)
        cfg = set_value(cfg, key, value, text=True)
    return cfg


__all__ = [
    "Config",
    "Layer",
    "WorldObject",
    "Bookmark",
    "apply_overrides",
    "set_value",
    "schema",
    "schema_rows",
    "params_markdown",
    "default_format",
    "OBJECT_KINDS",
    "SECTIONS",
]
