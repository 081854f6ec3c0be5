"""World-object meshes made in numpy: boxes, cylinders and spheres as flat arrays of
(position, normal, colour) vertices, three per triangle, in world space."""

from __future__ import annotations

import math

import numpy as np

from vkclouds.colour import srgb_to_linear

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


def object_vertices(objects) -> np.ndarray:
    """All objects as one VERTEX_DTYPE array (may be empty)."""
    chunks = []
    for o in objects:
        unit = _UNIT[o.kind]()
        pos = np.array([p for p, _ in unit], np.float64)
        nrm = np.array([n for _, n in unit], np.float64)
        sx, sy, sz = o.size
        if o.kind == "cylinder":
            sz = sx
        elif o.kind == "sphere":
            sy = sz = sx
        scale = np.array([sx, sy, sz])
        v = np.zeros(len(pos), VERTEX_DTYPE)
        v["position"] = pos * scale + np.asarray(o.position)
        n = nrm / scale  # normals transform by the inverse scale
        v["normal"] = n / np.linalg.norm(n, axis=1, keepdims=True)
        v["color"] = srgb_to_linear(o.color)
        chunks.append(v)
    return np.concatenate(chunks) if chunks else np.zeros(0, VERTEX_DTYPE)
