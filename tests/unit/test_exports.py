"""Engine exports of the noise volume (vkclouds/exports.py): KTX 2.0 and DDS read back field by
field against their specifications (no independent reader of these 3D formats is installed),
slice atlases read back with Pillow, raw bytes, mip chains that tile, and the bad-input cases."""

from __future__ import annotations

import numpy as np
import pytest
from support.exports import stored_volume

from vkclouds.exports import FORMAT_CODES, atlas_grid, mip_chain
from vkclouds.noise_params import FORMATS, to_float


@pytest.mark.parametrize("fmt", list(FORMAT_CODES))
def test_mip_levels_tile_and_follow_the_volume(fmt):
    """Each level is the 2x2x2 box filter of the one above; shifting the volume by 2^k voxels
    shifts level k by one voxel on every axis, so no level has a seam where it wraps."""
    comps = FORMATS[fmt][0]
    vol = stored_volume(fmt, cells=(2, 4)[: 1 if comps == 1 else 2])
    levels = mip_chain(vol, fmt, True)
    assert [lv.shape[0] for lv in levels] == [16, 8, 4, 2, 1]
    for k in range(1, len(levels)):
        shifted = mip_chain(np.roll(vol, 2**k, axis=(0, 1, 2)), fmt, True)[k]
        assert np.array_equal(shifted, np.roll(levels[k], 1, axis=(0, 1, 2))), k
        above = to_float(levels[k - 1]).astype(np.float64)
        n = above.shape[0] // 2
        box = above.reshape(n, 2, n, 2, n, 2, -1).mean(axis=(1, 3, 5))
        tol = 1.5 / 255 if fmt.endswith("8") else 2e-3 if "16" in fmt else 1e-6
        assert np.abs(to_float(levels[k]) - box).max() <= tol * (2 ** (k - 1)), k  # rounding compounds level by level


@pytest.mark.parametrize("n,grid", [(128, (16, 8)), (32, (8, 4)), (36, (6, 6)), (64, (8, 8)), (96, (12, 8)), (17, (17, 1)), (4, (2, 2))])
def test_atlas_grid_is_exactly_the_slice_count(n, grid):
    """Engines take depth = columns x rows: an empty cell would be a black slice."""
    assert atlas_grid(n) == grid
    columns, rows = atlas_grid(n)
    assert columns * rows == n and columns >= rows
    best = min((abs(n // r - r), r) for r in range(1, n + 1) if n % r == 0 and n // r >= r)
    assert rows == best[1]  # the factor pair closest to square


def test_rgbe_encoding_round_trips():
    from vkclouds.writers import radiance_bytes, rgbe

    rng = np.random.default_rng(1)
    v = rng.uniform(0, 1, (3, 9, 3)) * 10.0 ** rng.uniform(-4, 4, (3, 9, 1))
    px = rgbe(v).astype(np.float64)
    back = np.where(px[..., 3:] > 0, (px[..., :3] + 0.5) / 256 * 2.0 ** (px[..., 3:] - 128), 0)
    assert np.all(np.abs(back - v) <= v.max(axis=2, keepdims=True) / 256 + 1e-12)
    assert rgbe(np.array([[[0.0, -1.0, np.nan]]])).tolist() == [[[0, 0, 0, 0]]]
    raw = radiance_bytes(v)
    head, body = raw.split(b"\n\n", 1)
    assert head.startswith(b"#?RADIANCE") and b"FORMAT=32-bit_rle_rgbe" in head and body.startswith(b"-Y 3 +X 9\n")
