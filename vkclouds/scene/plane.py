"""The endless cloud sea, as nested square levels around the camera (geometry clipmaps with
CDLOD-style morphing):

- level 0 is the tessellated square of 1 x 1 m patches, H m across from its centre (H =
  ``clouds.radius`` rounded up to a multiple of the origin's snap, plane_half), grouped into
  chunks the CPU culls;
- level l >= 1 is a ring of c 2^(l - 1) m cells (c = ``clouds.ring_cell``, 4 or 2 m), H 2^l m
  across from its centre (H 2 / c of its cells), around the hole that level l - 1 fills.

4 m (the default, beside a 48 m plane) gives each ring a quarter of the triangles of 2 m (a CPU
device such as llvmpipe shades whole 4 x 4 blocks, so a ring of small triangles costs more than
its pixels) and leaves more of the relief to the light; with 2 m the rings' cells grow with their
distance as the 1 m plane's do at its edge, so every level carries the relief alike. The 1 m plane morphs by one doubling (2 m) or two
(4 m) to the first ring's cells at its edge, each ring by one to the next.

Each level's origin is the camera's x, z snapped *down* to the next level's cell size (level_cell),
so it sits on the next level's grid and its hole is off the ring's centre by 0 or 1 of the ring's
cells on each axis: four index lists per ring cover every case, and moving never changes a level's
topology. Every vertex slides onto the next level's grid as its Chebyshev distance from the camera
goes from ``morph_start`` to ``morph_end`` units of half the next level's cell (the plane's unit is
c / 2, a ring's its own cell; glsl/include/sea.glsl); the camera is less than two such units off
every level's centre, so a level has become the next one's grid wherever it meets it (no cracks)
and wherever a re-snap hands its cells over (no popping)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vkclouds.scene.contracts import BLOCK, PATCH

RING_BLOCK = 8  # cells a side of the blocks a ring is culled in


def plane_half(radius: float, ring_cell: int = 2) -> int:
    """H: the 1 m plane's half side in metres, clouds.radius rounded up to a multiple of the first
    ring's cell (``ring_cell``, m), and at least 5 of them: a ring's half side, 2 H / ring_cell of
    its cells, is even, and at least 10, which leaves a morph band of a unit or more (sea.glsl's
    morph needs one where the plane morphs by two doublings)."""
    return max(5 * ring_cell, ring_cell * math.ceil(radius / ring_cell - 1e-9))


def ring_half(half: int, ring_cell: int = 2) -> int:
    """Half the side of every ring, in its own cells: ring l reaches H 2^l m."""
    return 2 * half // ring_cell


def level_cell(level: int, ring_cell: int = 2) -> float:
    """Cell size of a level in metres: 1 for the plane, ring_cell 2^(level - 1) for ring ``level``."""
    return 1.0 if level == 0 else float(ring_cell * 2 ** (level - 1))


def morph_band(ring: int) -> tuple[float, float]:
    """Chebyshev distances, in half the next level's cells, over which a level morphs into the
    next one's grid (``ring``: ring_half, 10 or more). A ring's inner edge lies within h/2 + 1 of
    its cells of the camera, its outer edge beyond h - 2 (the camera is up to two cells off its
    centre): the band sits between, with half a cell to spare. In the plane's units (half the
    first ring's cell) its edge lies beyond h - 2 too."""
    return max(ring / 2 + 1.5, ring - 10.0), ring - 2.5


def level_count(radius: float, far_radius: float, fade_end: float, ring_cell: int = 2) -> int:
    """Levels drawn, the 1 m plane included: enough for the outermost level to cover the rim
    fade's circle wherever the camera is in its snap cell (1 when far_radius <= radius)."""
    half = plane_half(radius, ring_cell)
    if far_radius <= radius:
        return 1
    n = 2
    # the last ring reaches H 2^(n-1) m from its centre, which is up to 2 of its cells
    # (ring_cell 2^(n-1) m) off the camera
    while (half - ring_cell) * 2 ** (n - 1) < fade_end * far_radius:
        n += 1
    return n


def snap_origin(x: float, z: float, level: int = 0, ring_cell: int = 2) -> tuple[float, float]:
    """Level ``level``'s origin: x and z snapped down to the next level's cell size."""
    step = level_cell(level + 1, ring_cell)
    return float(math.floor(x / step) * step), float(math.floor(z / step) * step)


def level_origins(x: float, z: float, levels: int, ring_cell: int = 2) -> np.ndarray:
    return np.array([snap_origin(x, z, i, ring_cell) for i in range(levels)], np.float64)


@dataclass
class RingMesh:
    """One ring, in its own cells: the lattice of (2H + 1)^2 points and, for each of the four
    places the hole can be (dx, dz in {0, 1}, variant 2 dz + dx), two triangles a cell outside the
    hole, ordered by block, with each block's index range and cell bounds."""

    half: int
    lattice: np.ndarray  # float32 (points, 2): i, j in [-H, H]
    indices: np.ndarray  # uint32, the four variants one after another
    block_first: list  # per variant: first index of each block
    block_count: list  # per variant: indices of each block
    block_lo: list  # per variant: (blocks, 2) min cell corner
    block_hi: list  # per variant: (blocks, 2) max cell corner


def build_ring(half: int, block: int = RING_BLOCK) -> RingMesh:
    h, side = half, 2 * half + 1
    i, j = np.meshgrid(np.arange(-h, h), np.arange(-h, h), indexing="ij")
    i, j = i.ravel(), j.ravel()
    lattice = np.stack(np.meshgrid(np.arange(-h, h + 1), np.arange(-h, h + 1), indexing="ij"), -1).reshape(-1, 2)

    def point(a, b):
        return (a + h) * side + (b + h)

    indices, firsts, counts, los, his = [], [], [], [], []
    offset = 0
    for variant in range(4):
        dx, dz = variant & 1, variant >> 1
        hole = (i >= dx - h // 2) & (i < dx + h // 2) & (j >= dz - h // 2) & (j < dz + h // 2)
        ci, cj = i[~hole], j[~hole]
        bi, bj = np.floor_divide(ci + h, block), np.floor_divide(cj + h, block)
        # nearest the ring's centre (the camera) first, so the depth test rejects what a nearer
        # hill hides before it is shaded: blocks by the square they lie on, then by angle (the
        # blocks a view sees stay runs of consecutive ones), cells within a block likewise
        bx, bz = (bi + 0.5) * block - h, (bj + 0.5) * block - h
        cx, cz = ci + 0.5, cj + 0.5
        order = np.lexsort((np.arctan2(cz, cx), np.maximum(np.abs(cx), np.abs(cz)), bi, bj, np.arctan2(bz, bx), np.maximum(np.abs(bx), np.abs(bz))))
        ci, cj, bi, bj = ci[order], cj[order], bi[order], bj[order]
        # corners (0,0) (1,0) (1,1) (0,1), triangles (0,1,2) (0,2,3): the 1 m level's diagonal,
        # so a fully morphed fine cell is the coarse cell's triangle or a degenerate one
        quad = np.stack([point(ci, cj), point(ci + 1, cj), point(ci + 1, cj + 1), point(ci, cj + 1)], 1)
        idx = quad[:, [0, 1, 2, 0, 2, 3]].reshape(-1)
        key = bj * 1000003 + bi
        starts = np.concatenate([[0], np.nonzero(np.diff(key))[0] + 1])
        ends = np.concatenate([starts[1:], [len(key)]])
        firsts.append(offset + starts * 6)
        counts.append((ends - starts) * 6)
        los.append(np.stack([np.minimum.reduceat(ci, starts), np.minimum.reduceat(cj, starts)], 1).astype(np.float64))
        his.append(np.stack([np.maximum.reduceat(ci, starts), np.maximum.reduceat(cj, starts)], 1).astype(np.float64) + 1)
        indices.append(idx)
        offset += len(idx)
    return RingMesh(
        h, np.ascontiguousarray(lattice.astype(np.float32)), np.ascontiguousarray(np.concatenate(indices).astype(np.uint32)), firsts, counts, los, his
    )


@dataclass
class PlaneMesh:
    """Patch corners in plane-local metres, 4 vertices a patch, patches ordered by chunk; and the
    lattice of distinct corner points with each patch's 4 corner indices into it, so that the
    triangle paths shade a corner shared by four patches once (llvmpipe's vertex cache)."""

    corners: np.ndarray  # float32 (patches * 4, 2): x, z
    chunk_first: np.ndarray  # first patch of each chunk
    chunk_count: np.ndarray  # patches in each chunk
    chunk_lo: np.ndarray  # (chunks, 2) local x, z min of the chunk's patches
    chunk_hi: np.ndarray  # (chunks, 2)
    radius: float
    ring_cell: int = 2  # the first ring's cell (m): the origin snaps to it
    lattice: np.ndarray = None  # float32 (points, 2): distinct corner points
    corner_index: np.ndarray = None  # uint32 (patches, 4): corners of each patch in the lattice

    @property
    def patches(self) -> int:
        return len(self.corners) // 4

    @property
    def patch_min(self) -> np.ndarray:
        """The min corner of each patch (the one control point the tessellated pipeline takes)."""
        return np.ascontiguousarray(self.corners[0::4])


def build_plane(radius: float, ring_cell: int = 2, chunk: int = 8) -> PlaneMesh:
    """Level 0: the square of 1 m patches, plane_half(radius, ring_cell) m from its origin each way."""
    r = plane_half(radius, ring_cell)
    i, j = np.meshgrid(np.arange(-r, r), np.arange(-r, r), indexing="ij")
    i, j = i.ravel(), j.ravel()
    ci, cj = np.floor_divide(i, chunk), np.floor_divide(j, chunk)
    order = np.lexsort((i, j, ci, cj))
    i, j, ci, cj = i[order], j[order], ci[order], cj[order]
    key = ci * 100003 + cj
    starts = np.concatenate([[0], np.nonzero(np.diff(key))[0] + 1])
    counts = np.diff(np.concatenate([starts, [len(key)]]))
    # corner order (u, v): (0,0) (1,0) (1,1) (0,1); u along +x, v along +z, the same in every patch
    offs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    corners = (np.stack([i, j], 1)[:, None, :].astype(np.float32) + offs[None]).reshape(-1, 2)
    lo = np.stack([np.minimum.reduceat(i, starts), np.minimum.reduceat(j, starts)], 1).astype(np.float64)
    hi = np.stack([np.maximum.reduceat(i, starts), np.maximum.reduceat(j, starts)], 1).astype(np.float64) + 1
    lattice, inverse = np.unique(corners, axis=0, return_inverse=True)
    corner_index = inverse.reshape(-1, 4).astype(np.uint32)
    return PlaneMesh(
        np.ascontiguousarray(corners),
        starts,
        counts,
        lo,
        hi,
        float(radius),
        ring_cell,
        np.ascontiguousarray(lattice.astype(np.float32)),
        corner_index,
    )


# --------------------------------------------------------------- the GPU culling pass's tables
# glsl/cull.comp reads these (std430): a patch is its min corner, its control point and its four
# lattice corners; a block is its cell box, first index and index count, per hole variant.
CORNER_DTYPE = np.dtype([("corner", np.float32, 2)])  # a vertex of the plane's patches and of the rings' lattice (float32 x, z)
PATCH_DTYPE = PATCH.dtype  # glsl/cull.comp's Patches and Blocks (vkclouds/scene/contracts.py)
BLOCK_DTYPE = BLOCK.dtype


def draw_order(mesh: PlaneMesh) -> np.ndarray:
    """The 1 m level's patches nearest the middle of the camera's snap cell first (the camera is
    within the first ring's cell of the origin on each axis): the order the culling pass keeps,
    so the tessellated patches reach the depth test roughly front to back without a per-frame
    sort."""
    centre = mesh.patch_min.astype(np.float64) + 0.5 - mesh.ring_cell / 2
    return np.argsort(np.hypot(centre[:, 0], centre[:, 1]), kind="stable")


def patch_table(mesh: PlaneMesh) -> np.ndarray:
    order = draw_order(mesh)
    out = np.zeros(len(order), PATCH_DTYPE)
    out["lo"] = mesh.patch_min[order]
    out["id"] = order
    out["corners"] = mesh.corner_index[order]
    return out


def block_table(ring: RingMesh) -> tuple[np.ndarray, int]:
    """The Blocks buffer (two uvec4 headers, variant firsts and counts, then the blocks of the
    four hole variants one after another) and the largest variant's block count."""
    counts = [len(f) for f in ring.block_first]
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    blocks = np.zeros(sum(counts), BLOCK_DTYPE)
    blocks["box"] = np.concatenate([np.concatenate([lo, hi], 1) for lo, hi in zip(ring.block_lo, ring.block_hi, strict=True)])
    blocks["first"] = np.concatenate(ring.block_first)
    blocks["count"] = np.concatenate(ring.block_count)
    head = np.concatenate([firsts, counts]).astype(np.uint32)
    return np.concatenate([head.view(np.uint8), blocks.view(np.uint8)]), max(counts)
