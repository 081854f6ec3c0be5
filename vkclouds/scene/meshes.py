"""Meshes for world objects: glTF 2.0 and OBJ files (read with trimesh), the built-in cloud
shapes (puff, island, torus), placing them in the world, and welding them for the cloud material.

The cloud material displaces a mesh along a normal by the noise (glsl/include/mesh.glsl). A
mesh's own vertices are split wherever its UVs, normals or hard edges are: displacing each copy
along its own normal would tear the surface open there (the write-up's "splits the mesh on
texture seams"). ``weld`` merges every vertex that shares a position into one, with one smooth
normal (the area-weighted normals of the faces around it), so all copies of a point move
identically; the frame the light's bend uses is derived from that normal and world axes, never
from UVs (glsl/cloud_mesh.frag). Welding needs no manifold: an edge shared by three faces, or a
vertex where two sheets touch, is welded all the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vkclouds.meshfiles import Mesh, welded_faces


@dataclass(frozen=True)
class Welded:
    """A mesh welded by position: unique ``positions`` [n, 3], their smooth ``normals`` [n, 3],
    ``faces`` [m, 3] into them (degenerate triangles, of no area, dropped), and ``source`` [k] mapping each
    vertex of the mesh before welding to its welded vertex."""

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    source: np.ndarray


# ------------------------------------------------------------------------- built-in shapes


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


@lru_cache(maxsize=8)
def builtin_mesh(kind: str) -> Mesh:
    """The unit shapes: ``puff`` (a cloud blob one unit across, flattened underneath; 5,120 triangles), ``island``
    (a flat-bottomed bank one unit across and half a unit high), ``torus`` (one unit across, a
    tube 0.3 units thick); every one with its base (the torus: its centre) at the origin."""
    import trimesh

    if kind == "puff":
        v, f = _icosphere(4)  # 5,120 triangles
        v = v * 0.5
        v[:, 1] = np.maximum(v[:, 1], -0.3) + 0.3  # a flat underside, sitting on y = 0
        return Mesh(v, f, None)
    if kind == "island":
        v, f = _icosphere(4)
        v = v * np.array([0.5, 0.5, 0.5])
        v[:, 1] = np.maximum(v[:, 1], -0.1) + 0.1  # a flat bottom: the bank's base
        return Mesh(v, f, None)
    if kind == "torus":
        m = trimesh.creation.torus(major_radius=0.35, minor_radius=0.15, major_sections=64, minor_sections=24)
        return Mesh(np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64), None)
    raise ValueError(kind)


# ----------------------------------------------------------------------------- placement


def rotation_matrix(degrees) -> np.ndarray:
    """Rotation about x, then y, then z (world axes), by ``degrees``."""
    ax, ay, az = (math.radians(float(a)) for a in degrees)
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def placed(mesh: Mesh, scale, rotation, position) -> Mesh:
    """``mesh`` scaled, rotated (degrees about x, y, z) and moved into the world; its normals
    by the inverse transpose. A mirroring scale (an odd count of negative factors) turns the
    triangles round, so they keep facing outwards."""
    s = np.asarray(scale, np.float64)
    r = rotation_matrix(rotation)
    pos = (mesh.positions * s) @ r.T + np.asarray(position, np.float64)
    normals = None
    if mesh.normals is not None:
        n = (mesh.normals / s) @ r.T
        normals = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    faces = mesh.faces if np.prod(np.sign(s)) > 0 else mesh.faces[:, ::-1]
    return Mesh(pos, faces, normals)


# ---------------------------------------------------------------------------------- welding


def weld(mesh: Mesh) -> Welded:
    """Merge the vertices that share a position (within a millionth of the mesh's size, so a
    file's float round trips weld too) and give each one smooth normal (angle-weighted)."""
    positions, faces, source = welded_faces(mesh)
    return Welded(positions, smooth_normals(positions, faces), faces, source)


def face_edges(faces: np.ndarray) -> np.ndarray:
    """[3m, 2]: every triangle's edges (0 1), (1 2), (2 0), in that order, triangle by triangle
    within each."""
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def longest_edge(positions: np.ndarray, faces: np.ndarray) -> float:
    """The length of the mesh's longest triangle edge."""
    e = face_edges(faces)
    return float(np.max(np.linalg.norm(positions[e[:, 0]] - positions[e[:, 1]], axis=1)))


def split_long_edges(
    positions: np.ndarray, faces: np.ndarray, max_edge: float, max_faces: int, normals: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every triangle into four at its edges' midpoints until no edge is longer than
    ``max_edge`` or the next round would pass ``max_faces`` triangles. A midpoint is one vertex
    for both triangles of its edge (found by the edge's sorted ends), so a welded mesh stays
    welded, and the surface keeps its shape (its triangles are flat). With ``normals``, they are
    split too (a midpoint's: its ends' mean, normalised) and returned third."""
    p, f, n = positions, faces, normals
    while len(f):
        e = face_edges(f)
        longest = float(np.max(np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1)))
        if longest <= max_edge or 4 * len(f) > max_faces:
            break
        key = np.sort(e, axis=1)
        unique, inverse = np.unique(key, axis=0, return_inverse=True)
        mids = 0.5 * (p[unique[:, 0]] + p[unique[:, 1]])
        m = inverse.reshape(3, -1) + len(p)  # the midpoints of edges (0 1), (1 2), (2 0)
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        ab, bc, ca = m[0], m[1], m[2]
        f = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
        p = np.concatenate([p, mids])
        if n is not None:
            mn = n[unique[:, 0]] + n[unique[:, 1]]
            n = np.concatenate([n, mn / np.maximum(np.linalg.norm(mn, axis=1, keepdims=True), 1e-30)])
    return (p, f) if normals is None else (p, f, n)


def clustered(positions: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """A coarser version of a welded mesh: its vertices merged within cells of ``cell`` metres
    (each cluster at its members' mean), the triangles that collapse dropped. One indexed mesh,
    so it has no seams of its own (vkclouds/scene/objects.py: the cloud material's far levels)."""
    key = np.floor(positions / cell).astype(np.int64)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    count = np.bincount(inverse).astype(np.float64)
    p = np.stack([np.bincount(inverse, positions[:, i]) for i in range(3)], 1) / count[:, None]
    f = inverse[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):
        _, keep = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        f = f[np.sort(keep)]
    used, f = np.unique(f, return_inverse=True)
    return p[used], f.reshape(-1, 3)


def vertex_spacing(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """[n]: the mean length of each vertex's edges (the distance its geometry carries detail at:
    glsl/include/mesh.glsl's band limit); 0 for a vertex no triangle uses."""
    e = face_edges(faces)
    e = np.unique(np.sort(e, axis=1), axis=0)
    length = np.linalg.norm(positions[e[:, 0]] - positions[e[:, 1]], axis=1)
    total = np.zeros(len(positions))
    count = np.zeros(len(positions))
    for i in range(2):
        np.add.at(total, e[:, i], length)
        np.add.at(count, e[:, i], 1.0)
    return total / np.maximum(count, 1.0)


def smooth_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Each vertex's normal: its faces' normals weighted by the angle they make at it (so it does
    not depend on how a face was split into triangles: a cube's corner gets its diagonal); a
    vertex whose faces cancel (a sheet folded back on itself) takes the normal of its largest face."""
    a, b, c = (positions[faces[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)  # twice the area, along the face's normal
    unit = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    n = np.zeros_like(positions)
    for i, (p, q, r) in enumerate(((a, b, c), (b, c, a), (c, a, b))):
        u, v = q - p, r - p
        cos = np.einsum("ij,ij->i", u, v) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300)
        np.add.at(n, faces[:, i], unit * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    length = np.linalg.norm(n, axis=1)
    weak = length < 1e-9
    if weak.any():
        order = np.argsort(np.linalg.norm(fn, axis=1))  # smallest first: the largest face is written last
        best = np.zeros(len(positions), np.int64)
        for i in range(3):
            best[faces[order, i]] = order
        n[weak] = unit[best[weak]]
        length = np.linalg.norm(n, axis=1)
    return n / np.maximum(length, 1e-30)[:, None]


def is_watertight(faces: np.ndarray) -> bool:
    """Every edge shared by exactly two triangles, in opposite directions."""
    e = face_edges(faces)
    directed = e[:, 0].astype(np.int64) * (int(e.max()) + 1) + e[:, 1]
    if len(np.unique(directed)) != len(directed):
        return False
    undirected = np.sort(e, axis=1)
    _, counts = np.unique(undirected, axis=0, return_counts=True)
    return bool(np.all(counts == 2))
