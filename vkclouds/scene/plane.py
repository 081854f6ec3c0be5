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
    """Patch corners in plane-local metres, 4 vertices a patch, patches ordered by chunk."""

    corners: np.ndarray  # float32 (patches * 4, 2): x, z
    chunk_first: np.ndarray  # first patch of each chunk
    chunk_count: np.ndarray  # patches in each chunk
    chunk_lo: np.ndarray  # (chunks, 2) local x, z min of the chunk's patches
    chunk_hi: np.ndarray  # (chunks, 2)
    radius: float

    @property
    def patches(self) -> int:
        return len(self.corners) // 4

    def flat_triangles(self) -> np.ndarray:
        """The same patches as two triangles each (the untessellated baseline), float32 (patches*6, 2)."""
        c = self.corners.reshape(-1, 4, 2)
        return np.ascontiguousarray(c[:, [0, 1, 2, 0, 2, 3]].reshape(-1, 2))

    def visible_chunks(self, planes: np.ndarray, origin: tuple[int, int], height: float, bound: float) -> np.ndarray:
        """Indices of chunks whose box, grown by the displacement bound, meets the frustum."""
        ox, oz = origin
        lo = np.stack([self.chunk_lo[:, 0] + ox - bound, np.full(len(self.chunk_lo), height - bound), self.chunk_lo[:, 1] + oz - bound], 1)
        hi = np.stack([self.chunk_hi[:, 0] + ox + bound, np.full(len(self.chunk_hi), height + bound), self.chunk_hi[:, 1] + oz + bound], 1)
        return np.nonzero(boxes_visible(planes, lo, hi))[0]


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
    return PlaneMesh(np.ascontiguousarray(corners), starts, counts, lo, hi, float(radius))
