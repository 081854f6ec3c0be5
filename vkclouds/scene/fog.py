"""The cloud-surface estimate of glsl/include/fog.glsl in numpy (tests, tools): the noise volume
sampled like the GPU's REPEAT/trilinear sampler at the plane height, with the same layers and
the same band limit (glsl/include/sea.glsl)."""

from __future__ import annotations

import numpy as np

from vkclouds.scene.camera import Camera
from vkclouds.scene.layouts import feature_size
from vkclouds.scene.plane import level_count


def sample_repeat_trilinear(volume: np.ndarray, uvw: np.ndarray) -> np.ndarray:
    """``volume`` float [z, y, x]; ``uvw`` (..., 3) in texture units (x, y, z), wrapped."""
    n = np.array(volume.shape[::-1], np.float64)  # x, y, z sizes
    t = np.asarray(uvw, np.float64) * n - 0.5
    i0 = np.floor(t).astype(np.int64)
    f = t - i0
    out = 0.0
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                ix = (i0[..., 0] + dx) % volume.shape[2]
                iy = (i0[..., 1] + dy) % volume.shape[1]
                iz = (i0[..., 2] + dz) % volume.shape[0]
                w = (f[..., 0] if dx else 1 - f[..., 0]) * (f[..., 1] if dy else 1 - f[..., 1]) * (f[..., 2] if dz else 1 - f[..., 2])
                out = out + w * volume[iz, iy, ix]
    return out


def smoothstep(e0, e1, x):
    t = np.clip((np.asarray(x, np.float64) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def band_weight(cfg, feature: float, dist, focal_px: float, cell: float):
    """sea.glsl's band_weight: the pixel footprint's and the cells' limits, the smaller."""
    px = feature * focal_px / np.maximum(dist, 1e-3)
    b = cfg.clouds.band_px
    return np.minimum(smoothstep(b, 2 * b, px), smoothstep(0.5, 1.0, feature / cell))


def cloud_surface(cfg, volume: np.ndarray, mean: float, x, z, time: float | None = None) -> np.ndarray:
    """Estimated height of the displaced cloud surface above world (x, z), seen from
    cfg.camera at cfg.render's size (the band limit depends on both)."""
    c = cfg.clouds
    t = cfg.render.time if time is None else time
    cam = Camera.from_config(cfg.camera)
    focal = cam.focal_px(cfg.render.height)
    beyond = 2.0 ** level_count(c.radius, c.far_radius, c.fade_end)
    x, z = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(z, np.float64))
    p = np.stack([x, np.full(x.shape, c.height), z], -1)
    dist = np.linalg.norm(p - np.asarray(cam.position), axis=-1)
    for layer in c.layers:
        uvw = p * 0.01 * np.asarray(c.tiling) * layer.tiling + t * np.asarray(c.scroll)
        d = sample_repeat_trilinear(volume, uvw)
        w = band_weight(cfg, feature_size(cfg, layer), dist, focal, beyond)
        p[..., 1] += (d - mean) * w * c.displacement * layer.weight / layer.tiling
    return p[..., 1]
