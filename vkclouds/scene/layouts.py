"""std140 uniform layout of glsl/include/frame.glsl, mirrored by a numpy dtype with asserted
offsets, and filled from the config and camera (pure numpy; no Vulkan)."""

from __future__ import annotations

import math

import numpy as np

from vkclouds.scene.camera import Camera, frustum_planes

MAX_LAYERS = 4

# (name, numpy shape) in declaration order; every member is 16-byte aligned in std140.
_FIELDS = [
    ("view_proj", (4, 4)),
    ("inv_view_proj", (4, 4)),
    ("camera", (4,)),  # xyz position, w time (s)
    ("origin", (4,)),  # x, z of the snapped plane origin, plane height, radius
    ("screen", (4,)),  # width, height, focal length (px), target edge length (px)
    ("tess", (4,)),  # max level, displacement bound (m), fade start (m), fade end (m)
    ("frustum", (6, 4)),
    ("tiling", (4,)),  # xyz noise tiling (periods per 100 m), w noise mean
    ("scroll", (4,)),  # xyz noise scroll per second, w layer count
    ("layers", (MAX_LAYERS, 4)),  # tiling factor, displacement * weight, bump, 0
    ("sun_dir", (4,)),  # xyz towards the sun, w wrap
    ("sun_color", (4,)),  # linear rgb * intensity, w ambient strength
    ("sky_ambient", (4,)),
    ("bounce_ambient", (4,)),
    ("albedo", (4,)),
    ("fog_color", (4,)),
    ("fog", (4,)),  # start, end, band below the estimated cloud surface, 1 if that estimate is on
    ("sky_zenith", (4,)),
    ("sky_horizon", (4,)),
    ("bg0", (4,)),  # background: distance, height, size, count
    ("bg1", (4,)),  # coverage, transmission, phase g, silver
    ("bg2", (4,)),  # first azimuth (radians), seed, 0, 0
    ("bg_color", (4,)),  # linear rgb
]
FRAME_DTYPE = np.dtype([(n, np.float32, s) for n, s in _FIELDS])
FRAME_OFFSETS = {
    "view_proj": 0, "inv_view_proj": 64, "camera": 128, "origin": 144, "screen": 160, "tess": 176,
    "frustum": 192, "tiling": 288, "scroll": 304, "layers": 320, "sun_dir": 384, "sun_color": 400,
    "sky_ambient": 416, "bounce_ambient": 432, "albedo": 448, "fog_color": 464, "fog": 480,
    "sky_zenith": 496, "sky_horizon": 512, "bg0": 528, "bg1": 544, "bg2": 560, "bg_color": 576,
}
assert FRAME_DTYPE.itemsize == 592, FRAME_DTYPE.itemsize
assert all(FRAME_DTYPE.fields[k][1] == v for k, v in FRAME_OFFSETS.items())


def srgb_to_linear(c) -> np.ndarray:
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sun_direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.sin(a) * math.cos(e), math.sin(e), -math.cos(a) * math.cos(e)])


def displacement_bound(clouds, spread: float = 1.0) -> float:
    """Largest distance a vertex can move: per layer |d - mean| <= spread (the volume's measured
    largest deviation from its mean, at most 1) times displacement * weight / tiling."""
    return float(sum(clouds.displacement * layer.weight / layer.tiling for layer in clouds.layers) * spread)


def frame_uniforms(cfg, camera: Camera, origin: tuple[int, int], noise_mean: float, max_level: float,
                   width: int | None = None, height: int | None = None, spread: float = 1.0) -> np.ndarray:
    c, lt, fog = cfg.clouds, cfg.light, cfg.fog
    w = width or cfg.render.width
    h = height or cfg.render.height
    vp = camera.view_projection(w / h)
    u = np.zeros((), FRAME_DTYPE)
    u["view_proj"] = vp.T  # GLSL is column-major
    u["inv_view_proj"] = np.linalg.inv(vp).T
    u["camera"] = (*camera.position, cfg.render.time)
    u["origin"] = (origin[0], origin[1], c.height, c.radius)
    u["screen"] = (w, h, camera.focal_px(h), c.edge_px)
    u["tess"] = (min(c.max_level, max_level), displacement_bound(c, spread), c.fade_start * c.radius, c.fade_end * c.radius)
    u["frustum"] = frustum_planes(vp)
    u["tiling"] = (*c.tiling, noise_mean)
    u["scroll"] = (*c.scroll, len(c.layers))
    for i, layer in enumerate(c.layers):
        u["layers"][i] = (layer.tiling, c.displacement * layer.weight, c.bump, 0.0)
    u["sun_dir"] = (*sun_direction(lt.sun_elevation, lt.sun_azimuth), lt.wrap)
    u["sun_color"] = (*(srgb_to_linear(lt.sun_color) * lt.sun_intensity), lt.ambient)
    u["sky_ambient"] = (*srgb_to_linear(lt.sky_ambient), 0)
    u["bounce_ambient"] = (*srgb_to_linear(lt.bounce_ambient), 0)
    u["albedo"] = (*srgb_to_linear(lt.albedo), 0)
    u["fog_color"] = (*srgb_to_linear(fog.color), 0)
    u["fog"] = (fog.start, fog.end, fog.band, 1.0 if fog.clouds else 0.0)
    bg = cfg.background
    u["bg0"] = (bg.distance, bg.height, bg.size, bg.count if bg.enabled else 0)
    u["bg1"] = (bg.coverage, bg.transmission, bg.phase_g, bg.silver)
    u["bg2"] = (math.radians(bg.azimuth), bg.seed % 1024, 0, 0)
    u["bg_color"] = (*srgb_to_linear(bg.color), 0)
    u["sky_zenith"] = (*srgb_to_linear(lt.sky_zenith), 0)
    u["sky_horizon"] = (*srgb_to_linear(lt.sky_horizon), 0)
    return u
