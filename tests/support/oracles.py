"""The numpy references the GPU's passes are held to (the package itself runs on the GPU alone):
the culling pass's (glsl/cull.comp: which patches and ring blocks are drawn, their tessellation
levels and vertex bounds, the fog test), the aperiodic lookup (glsl/include/tiles.glsl) and the
fog's cloud-surface estimate (glsl/include/fog.glsl)."""

from __future__ import annotations

import numpy as np

from vkclouds.scene.camera import Camera, boxes_visible
from vkclouds.scene.contracts import TILE_CUT, TILE_SPACING
from vkclouds.scene.layouts import VALLEY_CALM, feature_size, fog_cull_distance, fog_cull_slope, haze
from vkclouds.scene.plane import level_cell, level_count


# ---------------------------------------------------------------- the culling pass (glsl/cull.comp)
def visible_patches(
    mesh,
    planes: np.ndarray,
    origin: tuple[int, int],
    height: float,
    bound: float,
    eye=None,
    fade_end: float | None = None,
    slide: float = 1.0,
    rise: float | None = None,
) -> np.ndarray:
    """Indices of the patches whose box (the sea's extent: from ``bound`` below the plane to
    ``rise`` above it, ``bound`` without; a height field, so not grown sideways) meets the frustum
    and lies within ``fade_end`` metres of the origin (beyond it the plane is pure fog
    colour, which the sky draws too), nearest to ``eye`` first so that depth testing rejects
    what lies behind. Chunks are tested first, then the patches of the chunks that pass.
    ``slide``: how far the morph moves a corner down (the first ring's cell less 1 m, 0 with
    no rings)."""
    ox, oz = origin
    rise = bound if rise is None else rise
    # boxes of the sea's vertical extent, grown on the low side by the morph's slide
    s = slide
    lo = np.stack([mesh.chunk_lo[:, 0] + ox - s, np.full(len(mesh.chunk_lo), height - bound), mesh.chunk_lo[:, 1] + oz - s], 1)
    hi = np.stack([mesh.chunk_hi[:, 0] + ox, np.full(len(mesh.chunk_hi), height + rise), mesh.chunk_hi[:, 1] + oz], 1)
    chunks = np.nonzero(boxes_visible(planes, lo, hi))[0]
    if not len(chunks):
        return np.zeros(0, np.int64)
    counts = mesh.chunk_count[chunks]
    run_start = np.repeat(mesh.chunk_first[chunks] - (np.cumsum(counts) - counts), counts)
    idx = run_start + np.arange(counts.sum())  # every patch of the kept chunks
    plo = mesh.patch_min[idx]
    lo = np.stack([plo[:, 0] + ox - s, np.full(len(idx), height - bound), plo[:, 1] + oz - s], 1)
    hi = lo + np.array([1 + s, bound + rise, 1 + s])
    keep = boxes_visible(planes, lo, hi)
    if fade_end is not None and eye is not None:
        # the patch point nearest the camera, across (the rim fade is a circle around it)
        e = np.array([eye[0] - ox, eye[2] - oz])
        nearest = np.clip(e, plo - s, plo + 1)
        keep &= np.linalg.norm(nearest - e, axis=1) <= fade_end
    idx = idx[keep]
    if eye is not None and len(idx):
        centre = mesh.patch_min[idx] + 0.5 + np.array([ox, oz])
        d = np.hypot(centre[:, 0] - eye[0], centre[:, 1] - eye[2])
        idx = idx[np.argsort(d, kind="stable")]
    return idx


def ring_draws(
    ring, rings, planes: np.ndarray, height: float, bound: float, eye, fade_end: float, fogged=None, rise: float | None = None
) -> list[tuple[int, int, int]]:
    """(first index, index count, level) runs of the rings' blocks whose box (the sea's extent,
    visible_patches', grown by the morph's slide) meets the frustum within the fade radius and
    is not wholly in solid fog (``fogged(across, farthest across, bottom, top)``, where the sky below the
    horizon is the same fog colour). ``rings``: (level, variant, origin, cell) of each ring;
    all of them are tested at once (numpy per call, not per ring)."""
    if not rings:
        return []
    level = np.concatenate([np.full(len(ring.block_lo[v]), lv) for lv, v, _, _ in rings])
    cell = np.concatenate([np.full(len(ring.block_lo[v]), c, np.float64) for _, v, _, c in rings])[:, None]
    origin = np.concatenate([np.broadcast_to(np.asarray(o, np.float64), (len(ring.block_lo[v]), 2)) for _, v, o, _ in rings])
    lo = np.concatenate([ring.block_lo[v] for _, v, _, _ in rings]) * cell + origin
    hi = np.concatenate([ring.block_hi[v] for _, v, _, _ in rings]) * cell + origin
    first = np.concatenate([ring.block_first[v] for _, v, _, _ in rings])
    count = np.concatenate([ring.block_count[v] for _, v, _, _ in rings])
    n = len(lo)
    rise = bound if rise is None else rise
    blo = np.stack([lo[:, 0] - cell[:, 0], np.full(n, height - bound), lo[:, 1] - cell[:, 0]], 1)
    bhi = np.stack([hi[:, 0], np.full(n, height + rise), hi[:, 1]], 1)
    keep = boxes_visible(planes, blo, bhi)
    e = np.array([eye[0], eye[2]])
    nearest = np.clip(e, lo - cell, hi)
    across = np.hypot(nearest[:, 0] - e[0], nearest[:, 1] - e[1])
    keep &= across <= fade_end
    if fogged is not None:
        farthest = np.maximum(np.abs(e - (lo - cell)), np.abs(hi - e))
        keep &= ~fogged(across, np.hypot(farthest[:, 0], farthest[:, 1]), height - bound, height + rise)
    level, first, count = level[keep], first[keep], count[keep]
    if not len(first):
        return []
    # merge blocks that follow each other in the index list (same ring, same variant)
    starts = np.concatenate([[True], (first[1:] != first[:-1] + count[:-1]) | (level[1:] != level[:-1])])
    idx = np.nonzero(starts)[0]
    totals = np.add.reduceat(count, idx)
    return list(zip(first[idx].tolist(), totals.tolist(), level[idx].tolist(), strict=True))


def ring_variant(origin, inner_origin, cell: float) -> int:
    """Which of the four index lists: where the hole (level l - 1's square) sits in the ring."""
    fx, fz = (inner_origin[0] - origin[0]) / cell, (inner_origin[1] - origin[1]) / cell
    if fx not in (0.0, 1.0) or fz not in (0.0, 1.0):
        raise ValueError(f"the level inside the ring at {tuple(origin)} ({cell:g} m cells) is off its grid: {tuple(inner_origin)}")
    return int(2 * fz + fx)


def edge_levels(patch_min: np.ndarray, origin: tuple[int, int], height: float, eye, focal_px: float, edge_px: float) -> np.ndarray:
    """Raw (unclamped) tessellation level of each patch's 4 edges, the formula of glsl/clouds.tesc
    (before the morph: the shader's levels are at most these)."""
    x = patch_min[:, 0].astype(np.float64) + origin[0]
    z = patch_min[:, 1].astype(np.float64) + origin[1]
    mids = np.stack([np.stack([x + 0.5, z], 1), np.stack([x + 1, z + 0.5], 1), np.stack([x + 0.5, z + 1], 1), np.stack([x, z + 0.5], 1)], 1)
    d = np.sqrt((mids[..., 0] - eye[0]) ** 2 + (height - eye[1]) ** 2 + (mids[..., 1] - eye[2]) ** 2)
    return focal_px / np.maximum(d, 1e-3) / edge_px


def tess_vertex_bound(levels: np.ndarray, max_level: float) -> np.ndarray:
    """An upper bound on the vertices the tessellator makes for each patch from its edge levels
    (fractional-odd spacing rounds a level up to the next odd integer n: at most (n + 2)^2)."""
    top = np.clip(levels.max(axis=1), 1.0, max_level)
    n = 2 * np.ceil((top - 1) / 2) + 1
    return (n + 2) ** 2


def fogged_test(cfg, eye):
    """``fogged(across, farthest, bottom, top)``: True for a piece of sea from ``across`` to
    ``farthest`` m from ``eye`` across, between heights ``bottom`` and ``top``, that is at
    least FOG_CULL fogged everywhere (the thinnest haze on the way is that towards the top), so
    that the fog-coloured sky below the horizon can show instead. Only from above the sea (from
    below, its far underside lies above the horizon, where the sky is not the fog colour), and
    only below the background clouds (fog_cull_slope)."""
    fog, h = cfg.fog, cfg.clouds.height
    limit, slope = fog_cull_distance(fog), fog_cull_slope(cfg, eye)

    def fogged(across, farthest, bottom, top):
        across, farthest = np.asarray(across), np.asarray(farthest)
        dy = max(bottom - eye[1], eye[1] - top, 0.0)
        thick = np.hypot(across, dy) * haze(fog, h, eye[1], top) >= limit
        return thick & (eye[1] >= top) & ((top - eye[1]) / np.maximum(farthest, 1e-9) < slope)

    return fogged


# ---------------------------------------------------------------- the aperiodic lookup (glsl/include/tiles.glsl)
def pcg3d(v: np.ndarray) -> np.ndarray:
    """glsl/include/hash.glsl's pcg3d on uint32 triples (..., 3)."""
    v = np.asarray(v, np.uint32) * np.uint32(1664525) + np.uint32(1013904223)
    x, y, z = (v[..., i].copy() for i in range(3))
    for _ in range(2):
        x += y * z
        y += z * x
        z += x * y
        if _ == 0:
            x ^= x >> np.uint32(16)
            y ^= y >> np.uint32(16)
            z ^= z >> np.uint32(16)
    return np.stack([x, y, z], -1)


def tiles_at(uv: np.ndarray):
    """The lattice corners (..., 3, 2) of plane points ``uv`` (..., 2) and the blend's weights
    (..., 3): the sharpened barycentric ones less the cut, over their root sum of squares."""
    q = np.asarray(uv, np.float64) / TILE_SPACING.value
    b = q[..., 1] * 1.1547005
    s = np.stack([q[..., 0] - 0.5 * b, b], -1)
    cell = np.floor(s)
    f = s - cell
    c = cell.astype(np.int64)
    low = (f[..., 0] + f[..., 1] < 1.0)[..., None, None]
    ids_lo = np.stack([c, c + (1, 0), c + (0, 1)], -2)
    ids_hi = np.stack([c + (1, 1), c + (0, 1), c + (1, 0)], -2)
    ids = np.where(low, ids_lo, ids_hi)
    bary_lo = np.stack([1 - f[..., 0] - f[..., 1], f[..., 0], f[..., 1]], -1)
    bary_hi = np.stack([f[..., 0] + f[..., 1] - 1, 1 - f[..., 0], 1 - f[..., 1]], -1)
    w = np.where(low[..., 0], bary_lo, bary_hi) ** 6
    w = np.maximum(w - TILE_CUT.value * w.sum(-1, keepdims=True), 0.0)
    return ids, w / np.sqrt((w * w).sum(-1, keepdims=True))


def tile_warp(ids: np.ndarray, salt: int) -> np.ndarray:
    """Each hexagon's (cos, sin, shift u, shift w) (..., 4): glsl/include/tiles.glsl's hash."""
    u = ids.astype(np.int64).astype(np.uint32)
    with np.errstate(over="ignore"):
        h = (u[..., 0] * np.uint32(0x8DA6B343)) ^ (u[..., 1] * np.uint32(0xD8163841)) ^ np.uint32((salt * 0xCB1AB31F) & 0xFFFFFFFF)
        h ^= h >> np.uint32(16)
        h *= np.uint32(0x7FEB352D)
        h ^= h >> np.uint32(15)
        h *= np.uint32(0x846CA68B)
        h ^= h >> np.uint32(16)
    t = (h & 511).astype(np.float64) / 256.0 - 1.0
    sign = np.where(h & 512, -1.0, 1.0)
    d = np.stack([1 - t * t, 2 * t], -1) * (sign / (1 + t * t))[..., None]
    shift = np.stack([(h >> np.uint32(10)) & 2047, (h >> np.uint32(21)) & 2047], -1) / 2048.0
    return np.concatenate([d, shift], -1)


def tiled(sample, uv: np.ndarray, salt: int, mean: float, on: bool = True) -> np.ndarray:
    """The aperiodic value at plane points ``uv`` (..., 2) of ``sample`` (a function of the
    turned and shifted points, (..., 2) -> (...)), around ``mean``; ``sample(uv)`` itself when
    not ``on`` (clouds.aperiodic off)."""
    if not on:
        return sample(uv)
    ids, w = tiles_at(uv)
    total = np.zeros(w.shape[:-1])
    for k in range(3):
        warp = tile_warp(ids[..., k, :], salt)
        at = np.stack(
            [
                warp[..., 0] * uv[..., 0] - warp[..., 1] * uv[..., 1] + warp[..., 2],
                warp[..., 1] * uv[..., 0] + warp[..., 0] * uv[..., 1] + warp[..., 3],
            ],
            -1,
        )
        total = total + w[..., k] * (sample(at) - mean)
    return mean + total


# ---------------------------------------------------------------- the fog's cloud-surface estimate (glsl/include/fog.glsl)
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
    return np.minimum(smoothstep(b, 2 * b, px), smoothstep(1.5, 3.0, feature / cell))


def layer_warp(cfg, i: int) -> np.ndarray:
    """vkclouds/scene/layouts.py's turn and offset of layer ``i`` (the coverage field: 4)."""
    turn = np.radians(cfg.clouds.rotation + cfg.clouds.twist * i)
    return np.array([np.cos(turn), np.sin(turn), (0.618034 * i) % 1.0, (0.414214 * i) % 1.0])


def turned(warp: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.stack([warp[0] * q[..., 0] - warp[1] * q[..., 1] + warp[2], warp[1] * q[..., 0] + warp[0] * q[..., 1] + warp[3]], -1)


def coverage(cfg, volume: np.ndarray, mean: float, spread: float, xz: np.ndarray) -> np.ndarray:
    """sea.glsl's coverage_at: the share of the layers' relief the coverage field leaves."""
    c = cfg.clouds
    uv = turned(layer_warp(cfg, 4), xz / c.coverage_scale)
    v = tiled(
        lambda at: sample_repeat_trilinear(volume, np.stack([at[..., 0], np.full(at.shape[:-1], 0.37), at[..., 1]], -1)),
        uv,
        4,
        mean,
        cfg.clouds.aperiodic,
    )
    t = 0.5 + 0.5 * (v - mean) / max(spread, 1e-4)
    return 1.0 - c.coverage * (1.0 - smoothstep(c.clearings - 0.12, c.clearings + 0.12, t))


def formations(cfg, volume: np.ndarray, mean: float, spread: float, xz: np.ndarray) -> np.ndarray:
    """sea.glsl's formation_at: the formations' height (m; 0 on the heaps, down to
    -clouds.formations), hex-tiled always, without a weather map."""
    c = cfg.clouds
    uv = xz / c.formation_scale + np.array([0.31, 0.77])
    d = tiled(lambda at: sample_repeat_trilinear(volume, np.stack([at[..., 0], np.full(at.shape[:-1], 0.37), at[..., 1]], -1)), uv, 5, mean) - mean
    x = np.clip(d * 3.0 / max(spread, 1e-4), -1.0, 1.0)
    return 0.5 * c.formations * (x * (1.5 - 0.5 * x * x) - 1.0)


def cloud_surface(cfg, volume: np.ndarray, mean: float, x, z, time: float | None = None) -> np.ndarray:
    """Estimated height of the displaced cloud surface above world (x, z), seen from
    cfg.camera at cfg.render's size (the band limit depends on both)."""
    c = cfg.clouds
    t = cfg.render.time if time is None else time
    cam = Camera.from_config(cfg.camera)
    focal = cam.focal_px(cfg.render.height)
    beyond = level_cell(level_count(c.radius, c.far_radius, c.fade_end, c.ring_cell), c.ring_cell)
    x, z = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(z, np.float64))
    p = np.stack([x, np.full(x.shape, c.height), z], -1)
    dist = np.linalg.norm(p - np.asarray(cam.position), axis=-1)
    spread = max(mean - volume.min(), volume.max() - mean)
    cover = coverage(cfg, volume, mean, spread, p[..., [0, 2]])
    for i, layer in enumerate(c.layers):
        k = np.asarray(c.tiling) * 0.01 * layer.tiling
        uv = turned(layer_warp(cfg, i), p[..., [0, 2]] * k[[0, 2]]) + t * np.asarray(c.scroll)[[0, 2]]
        y = c.height * k[1] + t * c.scroll[1]
        d = tiled(
            lambda at, y=y: sample_repeat_trilinear(volume, np.stack([at[..., 0], np.full(at.shape[:-1], y), at[..., 1]], -1)),
            uv,
            i,
            mean,
            c.aperiodic,
        )
        share = cover if i == 0 else 0.5 + 0.5 * cover
        w = band_weight(cfg, feature_size(cfg, layer), dist, focal, beyond)
        p[..., 1] += (d - mean) * w * share * c.displacement * layer.weight / layer.tiling
    if c.formations <= 0:
        return p[..., 1]
    # the formations under the puffs, which calm down into their valleys
    form = formations(cfg, volume, mean, spread, p[..., [0, 2]])
    calm = 1.0 - VALLEY_CALM * (-form / c.formations)
    feature = c.formation_scale / cfg.noise.cells[0]
    return c.height + (p[..., 1] - c.height) * calm + form * band_weight(cfg, feature, dist, focal, beyond)
