"""The cloud-surface estimate of glsl/include/fog.glsl in numpy (tests, tools): the noise volume
sampled like the GPU's REPEAT/trilinear sampler at the plane height, with the same layers."""

from __future__ import annotations

import numpy as np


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


def cloud_surface(cfg, volume: np.ndarray, mean: float, x, z, time: float | None = None) -> np.ndarray:
    """Estimated height of the displaced cloud surface above world (x, z)."""
    c = cfg.clouds
    t = cfg.render.time if time is None else time
    x, z = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(z, np.float64))
    p = np.stack([x, np.full(x.shape, c.height), z], -1)
    for layer in c.layers:
        uvw = p * 0.01 * np.asarray(c.tiling) * layer.tiling + t * np.asarray(c.scroll)
        d = sample_repeat_trilinear(volume, uvw)
        p[..., 1] += (d - mean) * c.displacement * layer.weight / layer.tiling
    return p[..., 1]
