"""Independent, vectorised numpy reference of the Worley volume (tests and benchmark baseline).

Straight from the definition in docs/ARCHITECTURE.md ("The noise volume"), in float64 global coordinates: for every
sub-sample point p (in cell units), F1 = the distance to the nearest feature point
``c + hash(c mod C)``. The 27 cells around floor(p) are searched first; points whose F1 could
be beaten from the next ring (F1 larger than the distance to the 3x3x3 block's faces) are
searched again over the 5x5x5 block, which always holds the true nearest point (the own
cell's point is at most sqrt(3) away, the third ring at least 2).
"""

from __future__ import annotations

import numpy as np

from vkclouds.noise_params import NoiseParams, _pcg3d, channel_key


def features(cells: np.ndarray, period: int, key) -> np.ndarray:
    """Absolute feature point of each integer cell (..., 3), wrapped by ``period`` for the hash."""
    wrapped = np.mod(cells, period).astype(np.uint32)
    with np.errstate(over="ignore"):
        h = _pcg3d(wrapped + np.array(key, np.uint32))
    return cells + (h >> np.uint32(8)).astype(np.float64) / 16777216.0


def f1(points: np.ndarray, period: int, key) -> np.ndarray:
    """Distance from each point (M, 3) in cell units to its nearest feature point."""
    base = np.floor(points)

    def search(pts, b, radius):
        r = np.arange(-radius, radius + 1)
        offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
        best = np.full(len(pts), np.inf)
        for o in offs:  # loop over cells, vectorised over points
            f = features(b + o, period, key)
            best = np.minimum(best, np.sum((pts - f) ** 2, axis=1))
        return np.sqrt(best)

    d = search(points, base, 1)
    frac = points - base
    margin = np.minimum(frac, 1.0 - frac).min(axis=1) + 1.0  # distance to the 3x3x3 block's faces
    redo = d > margin
    if np.any(redo):
        d[redo] = search(points[redo], base[redo], 2)
    return d


def reference_volume(params: NoiseParams, chunk_voxels: int = 4096) -> np.ndarray:
    """float32 volume [z, y, x, channel] (channels = len(cells)), before storage quantisation."""
    p = params.validate()
    n, s = p.size, p.supersample
    sub = (np.arange(s) + 0.5) / s
    # sub-sample offsets inside a voxel, (S^3, 3) in x, y, z order
    so = np.stack(np.meshgrid(sub, sub, sub, indexing="ij"), -1).reshape(-1, 3)
    zz, yy, xx = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    vox = np.stack([xx.ravel(), yy.ravel(), zz.ravel()], -1).astype(np.float64) + np.array(p.origin, np.float64)
    out = np.empty((n**3, p.channels), np.float32)
    for ch, cells in enumerate(p.cells):
        key = channel_key(p.seed, ch)
        for start in range(0, len(vox), chunk_voxels):
            v = vox[start : start + chunk_voxels]
            pts = ((v[:, None, :] + so[None, :, :]) * (cells / n)).reshape(-1, 3)
            d = f1(pts, cells, key)
            val = np.cos(d) if p.mapping == "cos" else 1.0 - d
            val = np.clip(val, 0.0, 1.0).reshape(len(v), -1).mean(axis=1)
            out[start : start + len(v), ch] = (1.0 - val) if p.invert else val
    return out.reshape(n, n, n, p.channels)
