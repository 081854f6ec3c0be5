"""The endless cloud sea (vkclouds/scene/plane.py, glsl/include/sea.glsl): rings to the horizon
from any height, without cracks at level boundaries, popping when a level re-snaps, or shimmer
far away; rendered on the test device with strict validation."""

from __future__ import annotations

import numpy as np
import pytest
from support.oracles import ring_variant

from vkclouds.scene.plane import build_ring, level_cell, level_count, level_origins, morph_band, plane_half, ring_half


# ---------------------------------------------------------------- CPU: the level layout
@pytest.mark.parametrize("ring_cell", [2, 4])
@pytest.mark.parametrize("x", [0.0, 0.3, 1.99, 2.0, 3.99, 4.0, 5.5, -3.7, 1000.25, -777.5])
def test_every_level_sits_on_the_next_ones_grid_and_its_hole_fits(x, ring_cell):
    """A level's origin is on the next level's grid, the camera is within the next level's cell
    of every origin, and the hole of each ring is exactly the square of the level inside it:
    level l reaches H 2^l m from its centre, whatever the rings' cells."""
    half = plane_half(32, ring_cell)
    assert half == 32
    cells = [level_cell(lv, ring_cell) for lv in range(9)]
    assert cells[:3] == [1.0, ring_cell, 2 * ring_cell] and all(b == 2 * a for a, b in zip(cells[1:], cells[2:], strict=False))
    origins = level_origins(x, -x / 3, 8, ring_cell)
    for level in range(8):
        step = cells[level + 1]
        assert np.all(np.mod(origins[level], step) == 0)
        off = np.array([x, -x / 3]) - origins[level]
        assert np.all((off >= 0) & (off < step))
    rh = ring_half(half, ring_cell)
    assert rh == 2 * half // ring_cell and rh % 2 == 0
    ring = build_ring(rh)
    for level in range(1, 8):
        cell = cells[level]
        assert rh * cell == half * 2**level  # the ring's extent
        variant = ring_variant(origins[level], origins[level - 1], cell)
        # the cells of this variant and the inner square, both in world metres
        first = ring.block_first[variant][0]
        last = ring.block_first[variant][-1] + ring.block_count[variant][-1]
        tris = ring.indices[first:last].reshape(-1, 6)
        corner = ring.lattice[tris[:, 0]] * cell + origins[level]
        inner_lo = origins[level - 1] - half * 2 ** (level - 1)
        inner_hi = origins[level - 1] + half * 2 ** (level - 1)
        inside = np.all((corner >= inner_lo) & (corner < inner_hi), axis=1)
        assert not inside.any()  # no cell of the ring covers the inner level
        assert len(tris) == (2 * rh) ** 2 - rh**2  # and it has every other cell of its square


def test_the_morph_band_lies_between_a_levels_edges():
    """The band over which a level becomes the next one's grid starts outside its hole (the
    inner level's edge can be h/2 + 1 cells away) and ends inside its own edge (h - 2), and is
    a unit or more wide, for every ring the radii give (h = 10 is the smallest)."""
    for radius in (10, 16, 19, 32, 64, 400):
        for ring_cell in (2, 4):
            h = ring_half(plane_half(radius, ring_cell), ring_cell)
            start, end = morph_band(h)
            assert h / 2 + 1 < start <= end - 1 < h - 3, (radius, ring_cell)
            assert plane_half(radius, ring_cell) >= radius


@pytest.mark.parametrize("ring_cell", [2, 4])
def test_level_count_grows_with_the_log_of_the_radius(ring_cell):
    counts = [level_count(32, r, 0.92, ring_cell) for r in (32, 1000, 2000, 4000, 8000)]
    assert counts[0] == 1  # far_radius == radius: the 1 m plane alone
    assert counts == sorted(counts) and counts[-1] - counts[1] == 3  # 8x the radius: 3 more levels
    half = plane_half(32, ring_cell)
    for r, n in zip((1000, 2000, 4000, 8000), counts[1:], strict=True):
        # the last level holds the rim fade with the camera two of its cells off its centre
        assert half * 2 ** (n - 1) - 2 * level_cell(n - 1, ring_cell) >= 0.92 * r
        assert half * 2 ** (n - 2) - 2 * level_cell(n - 2, ring_cell) < 0.92 * r  # and no more levels


# ---------------------------------------------------------------- the far sea's cheaper fragments
def test_the_faces_no_ray_meets_first_are_culled_only_outside_the_layer():
    from vkclouds.renderer.clouds import sea_faces

    # the top side is the back face of the pipelines' winding; mirrored axes swap it
    assert sea_faces(13.0, 0.0, 9.6, False) == "VK_CULL_MODE_FRONT_BIT"
    assert sea_faces(13.0, 0.0, 9.6, True) == "VK_CULL_MODE_BACK_BIT"
    assert sea_faces(-50.0, 0.0, 9.6, False) == "VK_CULL_MODE_BACK_BIT"
    assert sea_faces(-50.0, 0.0, 9.6, True) == "VK_CULL_MODE_FRONT_BIT"
    for y in (9.6, 3.0, 0.0, -9.6):  # inside the band the displacement can reach: nothing
        assert sea_faces(y, 0.0, 9.6, False) is None
    assert sea_faces(105.0, 100.0, 9.6, False) is None  # relative to the plane's height
    assert sea_faces(110.0, 100.0, 9.6, False) == "VK_CULL_MODE_FRONT_BIT"
    # the formations' valleys sink further: from 13 m above the layers' bound it is still above
    assert sea_faces(13.0, 0.0, 9.6, False, 40.0) == "VK_CULL_MODE_FRONT_BIT"
    assert sea_faces(-45.0, 0.0, 9.6, False, 40.0) is None
    assert sea_faces(-50.0, 0.0, 9.6, False, 40.0) == "VK_CULL_MODE_BACK_BIT"


def test_each_rings_blocks_are_drawn_nearest_the_camera_first():
    """Blocks (and the cells within them) go out from the ring's middle, so that the depth test
    rejects what a nearer hill hides before it is lit; those a view sees stay runs."""
    h = plane_half(32.0)
    ring = build_ring(h)
    for v in range(4):
        # each block's place in the ring's 8 x 8-cell grid, about the ring's middle
        centre = np.floor((ring.block_lo[v] + h) / 8.0) * 8.0 + 4.0 - h
        square = np.max(np.abs(centre), axis=1)
        assert (np.diff(square) >= 0).all()  # never back to an inner square of blocks
        cells = ring.indices[ring.block_first[v][0] : ring.block_first[v][0] + ring.block_count[v][0]].reshape(-1, 6)[:, 0]
        lat = ring.lattice[cells] + 0.5
        r = np.max(np.abs(lat), axis=1)
        assert (np.diff(r) >= 0).all()  # within a block too
