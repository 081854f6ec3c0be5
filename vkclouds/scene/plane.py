"""The round cloud plane: 1 x 1 m quad patches within radius R, grouped into square chunks
that the CPU culls against the frustum before drawing, and the origin snapped to the nearest
metre of the camera's x and z (so the topology never pops as the plane follows the camera)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vkclouds.scene.camera import boxes_visible


def snap_origin(x: float, z: float) -> tuple[int, int]:
    """Nearest metre (half rounds up, unlike numpy's banker's rounding)."""
    return int(math.floor(x + 0.5)), int(math.floor(z + 0.5))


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
    lattice: np.ndarray = None  # float32 (points, 2): distinct corner points
    corner_index: np.ndarray = None  # uint32 (patches, 4): corners of each patch in the lattice

    @property
    def patches(self) -> int:
        return len(self.corners) // 4

    def visible_patches(self, planes: np.ndarray, origin: tuple[int, int], height: float, bound: float,
                        eye=None, fade_end: float | None = None) -> np.ndarray:
        """Indices of the patches whose box, grown by the displacement bound, meets the frustum
        and lies within ``fade_end`` metres of the origin (beyond it the plane is pure fog
        colour, which the sky draws too), nearest to ``eye`` first so that depth testing rejects
        what lies behind. Chunks are tested first, then the patches of the chunks that pass."""
        ox, oz = origin
        lo = np.stack([self.chunk_lo[:, 0] + ox - bound, np.full(len(self.chunk_lo), height - bound), self.chunk_lo[:, 1] + oz - bound], 1)
        hi = np.stack([self.chunk_hi[:, 0] + ox + bound, np.full(len(self.chunk_hi), height + bound), self.chunk_hi[:, 1] + oz + bound], 1)
        chunks = np.nonzero(boxes_visible(planes, lo, hi))[0]
        if not len(chunks):
            return np.zeros(0, np.int64)
        counts = self.chunk_count[chunks]
        run_start = np.repeat(self.chunk_first[chunks] - (np.cumsum(counts) - counts), counts)
        idx = run_start + np.arange(counts.sum())  # every patch of the kept chunks
        plo = self.patch_min[idx]
        lo = np.stack([plo[:, 0] + ox - bound, np.full(len(idx), height - bound), plo[:, 1] + oz - bound], 1)
        hi = lo + np.array([1 + 2 * bound, 2 * bound, 1 + 2 * bound])
        keep = boxes_visible(planes, lo, hi)
        if fade_end is not None:
            nearest = np.clip(0.0, plo, plo + 1)  # the patch point nearest the origin (plane-local)
            keep &= np.linalg.norm(nearest, axis=1) <= fade_end + bound
        idx = idx[keep]
        if eye is not None and len(idx):
            centre = self.patch_min[idx] + 0.5 + np.array([ox, oz])
            d = np.hypot(centre[:, 0] - eye[0], centre[:, 1] - eye[2])
            idx = idx[np.argsort(d, kind="stable")]
        return idx

    @property
    def patch_min(self) -> np.ndarray:
        """The min corner of each patch (the one control point the tessellated pipeline takes)."""
        return np.ascontiguousarray(self.corners[0::4])


def edge_levels(patch_min: np.ndarray, origin: tuple[int, int], height: float, eye, focal_px: float, edge_px: float) -> np.ndarray:
    """Raw (unclamped) tessellation level of each patch's 4 edges, the formula of glsl/clouds.tesc."""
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


def batches(cost: np.ndarray, budget: float) -> list[tuple[int, int]]:
    """Split a sequence into consecutive (first, count) runs whose summed cost stays within budget
    (greedy; an item over budget on its own still gets a run)."""
    csum = np.concatenate([[0.0], np.cumsum(cost, dtype=np.float64)])
    out, first, n = [], 0, len(cost)
    while first < n:
        end = int(np.searchsorted(csum, csum[first] + budget, side="right")) - 1
        end = min(max(end, first + 1), n)
        out.append((first, end - first))
        first = end
    return out


def patch_indices(patches: np.ndarray, mesh: PlaneMesh | None = None) -> np.ndarray:
    """uint32 indices drawing ``patches``: into ``patch_min`` (one control point a patch), or,
    given the mesh, into its ``lattice`` as two triangles a patch."""
    if mesh is None:
        return np.ascontiguousarray(patches.astype(np.uint32))
    return np.ascontiguousarray(mesh.corner_index[patches][:, [0, 1, 2, 0, 2, 3]].reshape(-1))


def build_plane(radius: float, chunk: int = 8) -> PlaneMesh:
    r = int(math.ceil(radius))
    i, j = np.meshgrid(np.arange(-r, r), np.arange(-r, r), indexing="ij")
    i, j = i.ravel(), j.ravel()
    inside = (i + 0.5) ** 2 + (j + 0.5) ** 2 <= radius**2
    i, j = i[inside], j[inside]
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
    return PlaneMesh(np.ascontiguousarray(corners), starts, counts, lo, hi, float(radius),
                     np.ascontiguousarray(lattice.astype(np.float32)), corner_index)
