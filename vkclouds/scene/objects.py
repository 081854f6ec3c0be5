"""World objects as GPU vertex arrays, in world space: the solid ones as flat arrays of
(position, normal, colour) vertices, three per triangle (boxes, cylinders and spheres made in
numpy; the cloud shapes and mesh files from vkclouds/scene/meshes.py); the cloud-material ones
welded (``cloud_vertices``: position, smooth normal, displacement share, and triangle indices)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vkclouds.colour import srgb_to_linear
from vkclouds.errors import ConfigError
from vkclouds.meshfiles import load_mesh_file
from vkclouds.scene.meshes import (
    Mesh,
    builtin_mesh,
    clustered,
    is_watertight,
    longest_edge,
    placed,
    smooth_normals,
    split_long_edges,
    vertex_spacing,
    weld,
)

VERTEX_DTYPE = np.dtype([("position", np.float32, 3), ("normal", np.float32, 3), ("color", np.float32, 3)])
assert VERTEX_DTYPE.itemsize == 36


def _box():
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.zeros(3), np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v[(axis + 2) % 3] = 1.0
            if sign < 0:
                u, v = v, u
            c = n * 0.5
            quad = [c - u / 2 - v / 2, c + u / 2 - v / 2, c + u / 2 + v / 2, c - u / 2 + v / 2]
            for tri in ((0, 1, 2), (0, 2, 3)):
                faces += [(quad[t] + np.array([0, 0.5, 0]), n) for t in tri]  # bottom at y = 0
    return faces


def _cylinder(segments=32):
    out = []
    for s in range(segments):
        a0, a1 = 2 * math.pi * s / segments, 2 * math.pi * (s + 1) / segments
        p0 = np.array([math.cos(a0) * 0.5, 0.0, math.sin(a0) * 0.5])
        p1 = np.array([math.cos(a1) * 0.5, 0.0, math.sin(a1) * 0.5])
        n0, n1 = p0 * 2, p1 * 2
        up = np.array([0.0, 1.0, 0.0])
        out += [(p0, n0), (p1 + up, n1), (p1, n1), (p0, n0), (p0 + up, n0), (p1 + up, n1)]
        out += [(up, up), (p1 + up, up), (p0 + up, up)]  # top cap
        out += [(np.zeros(3), -up), (p0, -up), (p1, -up)]  # bottom cap
    return out


def _sphere(rings=16, segments=32):
    def point(i, j):
        th, ph = math.pi * i / rings, 2 * math.pi * j / segments
        n = np.array([math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)])
        return n * 0.5, n

    out = []
    for i in range(rings):
        for j in range(segments):
            a, b, c, d = point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)
            out += [a, c, b, a, d, c]
    return out


_UNIT = {"box": _box, "cylinder": _cylinder, "sphere": _sphere}


PRIMITIVES = ("box", "cylinder", "sphere")
CLOUD_DTYPE = np.dtype([("position", np.float32, 3), ("normal", np.float32, 3), ("share", np.float32), ("spacing", np.float32)])
assert CLOUD_DTYPE.itemsize == 32


def _primitive(o) -> tuple[np.ndarray, np.ndarray]:
    """A box, cylinder or sphere: world positions and normals, three a triangle."""
    unit = _UNIT[o.kind]()
    pos = np.array([p for p, _ in unit], np.float64)
    nrm = np.array([n for _, n in unit], np.float64)
    sx, sy, sz = o.size
    if o.kind == "cylinder":
        sz = sx
    elif o.kind == "sphere":
        sy = sz = sx
    scale = np.array([sx, sy, sz])
    n = nrm / scale  # normals transform by the inverse scale
    pos, n = pos * scale, n / np.linalg.norm(n, axis=1, keepdims=True)
    if _moved(o):
        m = placed(Mesh(pos, np.arange(len(pos)).reshape(-1, 3), n), o.scale, o.rotation, (0.0, 0.0, 0.0))
        pos, n = m.positions[m.faces.reshape(-1)], m.normals[m.faces.reshape(-1)]
    return pos + np.asarray(o.position), n


def _moved(o) -> bool:
    return tuple(o.scale) != (1.0, 1.0, 1.0) or tuple(o.rotation) != (0.0, 0.0, 0.0)


def object_mesh(o) -> Mesh:
    """Any world object as an indexed mesh in world space (a primitive's triangles unshared)."""
    if o.kind in PRIMITIVES:
        pos, n = _primitive(o)
        return Mesh(pos, np.arange(len(pos), dtype=np.int64).reshape(-1, 3), n)
    if o.kind == "mesh":
        unit = load_mesh_file(Path(o.path))
        size = (1.0, 1.0, 1.0)
    else:
        unit, size = builtin_mesh(o.kind), o.size
    sized = placed(unit, size, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return placed(sized, o.scale, o.rotation, o.position)


def object_vertices(objects) -> np.ndarray:
    """The solid objects as one VERTEX_DTYPE array (may be empty)."""
    chunks = []
    for o in objects:
        if o.material != "solid":
            continue
        if o.kind in PRIMITIVES:
            pos, n = _primitive(o)
        else:
            m = object_mesh(o)
            if o.normals == "mesh" and m.normals is not None:
                normals = m.normals
            else:  # smooth over the welded surface (the file's splits stay hard only where asked)
                w = weld(m)
                normals = w.normals[w.source]
            idx = m.faces.reshape(-1)
            pos, n = m.positions[idx], normals[idx]
        v = np.zeros(len(pos), VERTEX_DTYPE)
        v["position"] = pos
        v["normal"] = n
        v["color"] = srgb_to_linear(o.color)
        chunks.append(v)
    return np.concatenate(chunks) if chunks else np.zeros(0, VERTEX_DTYPE)


@dataclass(frozen=True)
class CloudPart:
    """One cloud-material object in the shared buffers: each of its levels of detail (finest
    first) as (first index, index count, longest edge, mean edge in metres), and a sphere around
    it (what the choice of level and of the tessellated or the direct path needs)."""

    lods: tuple[tuple[int, int, float, float], ...]
    centre: tuple[float, float, float]
    radius: float
    closed: bool  # welded, watertight: its inside is never seen
    share: float  # its share of clouds.displacement


MIN_LOD_TRIANGLES = 60  # the coarsest level of detail made


def _cloud_levels(m: Mesh, w: Mesh, o) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(positions, triangles, normals) of one object's levels of detail, finest first, from its
    placed mesh ``m`` and that welded, ``w``: the welded mesh with its long edges split (1/24 of
    the object's size: close up the tessellation's cap still carries the noise), then coarser
    ones of it, each merging vertices within twice the last one's spacing (welded meshes of their
    own, so none opens a seam)."""
    size = float(np.linalg.norm(np.ptp(w.positions, axis=0)))
    budget = max(64 * len(w.faces), 20000)
    if o.normals == "mesh":  # the file's vertices and normals as they are: one level
        pos, tri, nrm = split_long_edges(m.positions, m.faces, size / 24.0, budget, m.normals)
        return [(pos, tri, nrm)]
    pos, tri = split_long_edges(w.positions, w.faces, size / 24.0, budget)
    levels = [(pos, tri, smooth_normals(pos, tri))]
    cell = math.sqrt(2.0) * float(np.mean(vertex_spacing(pos, tri)))
    while len(levels[-1][1]) > 2 * MIN_LOD_TRIANGLES and cell < size:
        p, f = clustered(levels[-1][0], levels[-1][1], cell)
        if len(f) < MIN_LOD_TRIANGLES:
            break
        levels.append((p, f, smooth_normals(p, f)))
        cell *= math.sqrt(2.0)
    return levels


def cloud_vertices(objects) -> tuple[np.ndarray, np.ndarray, list[CloudPart]]:
    """The cloud-material objects as one CLOUD_DTYPE vertex array, its uint32 triangle indices
    (both may be empty) and each object's CloudPart: welded by position, unless an object asks
    for its file's own normals (``normals = "mesh"``: its copies of a point then move apart where
    those differ), each with its levels of detail."""
    verts, faces, parts, base, first = [], [], [], 0, 0
    for i, o in enumerate(objects):
        if o.material != "cloud":
            continue
        m = object_mesh(o)
        if o.normals == "mesh" and m.normals is None:
            raise ConfigError(f'objects[{i}]: normals = "mesh" but {o.path or o.kind} has no normals of its own; use "welded"')
        w = weld(m)
        lods = []
        for pos, tri, nrm in _cloud_levels(m, w, o):
            v = np.zeros(len(pos), CLOUD_DTYPE)
            spacing = vertex_spacing(pos, tri)
            v["position"], v["normal"], v["share"], v["spacing"] = pos, nrm, o.displacement, spacing
            verts.append(v)
            faces.append(tri + base)
            base += len(pos)
            lods.append((first, 3 * len(tri), longest_edge(pos, tri), float(np.mean(spacing))))
            first += 3 * len(tri)
        p = w.positions
        centre = 0.5 * (p.min(axis=0) + p.max(axis=0))
        closed = o.normals != "mesh" and is_watertight(w.faces)
        parts.append(
            CloudPart(tuple(lods), tuple(float(c) for c in centre), float(np.max(np.linalg.norm(p - centre, axis=1))), closed, float(o.displacement))
        )
    if not verts:
        return np.zeros(0, CLOUD_DTYPE), np.zeros(0, np.uint32), []
    return np.concatenate(verts), np.concatenate(faces).astype(np.uint32).reshape(-1), parts


def object_reach(objects) -> np.ndarray:
    """[n, 3]: each object's centre across (x, z) and the radius of a circle around it."""
    out = []
    for o in objects:
        if o.kind in ("box", "cylinder", "sphere") and not _moved(o):
            out.append([o.position[0], o.position[2], 0.5 * math.hypot(o.size[0], o.size[2] if o.kind == "box" else o.size[0])])
            continue
        p = object_mesh(o).positions
        lo, hi = p.min(axis=0), p.max(axis=0)
        c = 0.5 * (lo + hi)
        out.append([c[0], c[2], float(np.max(np.hypot(p[:, 0] - c[0], p[:, 2] - c[2])))])
    return np.array(out, np.float64).reshape(-1, 3)
