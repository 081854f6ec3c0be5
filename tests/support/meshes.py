"""Meshes as files have them (a split cube, a seamed UV sphere), written as glb, and a preset that
places one."""

from __future__ import annotations

import math

import numpy as np

from vkclouds.meshfiles import Mesh


def split_cube() -> Mesh:
    """A unit cube as files have it: 24 vertices, each face with its own normals (and UVs):
    every corner is three copies of one position."""
    pos, nrm, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.roll(n, 1) if sign > 0 else np.roll(n, 2), np.roll(n, 2) if sign > 0 else np.roll(n, 1)
            u, v = np.abs(u), np.abs(v)
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append(0.5 * (n + a * u + b * v))
                nrm.append(n)
            quad = [base, base + 1, base + 2, base + 3]
            tri = [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
            if np.dot(np.cross(u, v), n) < 0:
                tri = [t[::-1] for t in tri]
            faces += tri
    return Mesh(np.array(pos), np.array(faces), np.array(nrm))


def seamed_sphere(rings: int = 12, segments: int = 24) -> Mesh:
    """A UV sphere as exporters write it: the seam column repeated (u = 0 and u = 1) and one pole
    vertex a segment, normals from the centre."""
    pos, faces = [], []
    for i in range(rings + 1):
        for j in range(segments + 1):
            th, ph = math.pi * i / rings, 2 * math.pi * (j % segments) / segments
            pos.append([0.5 * math.sin(th) * math.cos(ph), 0.5 * math.cos(th), 0.5 * math.sin(th) * math.sin(ph)])

    def at(i, j):
        return i * (segments + 1) + j

    for i in range(rings):
        for j in range(segments):
            a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
            if i > 0:
                faces.append((a, d, c))
            if i < rings - 1:
                faces.append((a, c, b))
    p = np.array(pos)
    f = np.array(faces)
    # outward winding
    cen = p[f].mean(axis=1)
    nrm_f = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    flip = np.einsum("ij,ij->i", nrm_f, cen) < 0
    f[flip] = f[flip][:, ::-1]
    return Mesh(p, f, p / np.linalg.norm(p, axis=1, keepdims=True))


def write_glb(path, mesh: Mesh) -> None:
    import trimesh

    m = trimesh.Trimesh(mesh.positions, mesh.faces, vertex_normals=mesh.normals, process=False)
    path.write_bytes(m.export(file_type="glb"))


def preset_with(tmp_path, obj: str) -> str:
    path = tmp_path / "scene.toml"
    path.write_text(f'[[objects]]\nkind = "mesh"\nmaterial = "cloud"\n{obj}\n')
    return str(path)


def gltf_accessor(g, blob: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` of a loaded pygltflib document as numpy: float or uint32 data, dense or
    sparse (zeros with the sparse values at their indices), one row an element."""
    acc = g.accessors[index]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc.type]
    dtype = {5126: np.float32, 5125: np.uint32}[acc.componentType]

    def view(i, dt, n):
        return np.frombuffer(blob, dt, n, g.bufferViews[i].byteOffset or 0)

    out = np.zeros(acc.count * width, dtype)
    if acc.bufferView is not None:
        out[:] = np.frombuffer(blob, dtype, acc.count * width, (g.bufferViews[acc.bufferView].byteOffset or 0) + (acc.byteOffset or 0))
    if acc.sparse is not None:
        at = view(acc.sparse.indices.bufferView, {5125: np.uint32, 5123: np.uint16}[acc.sparse.indices.componentType], acc.sparse.count)
        vals = view(acc.sparse.values.bufferView, dtype, acc.sparse.count * width).reshape(-1, width)
        out.reshape(-1, width)[at] = vals
    return out.reshape(acc.count, width) if width > 1 else out


def played_frames(path, fps: float, frames: int) -> dict:
    """What a player looping a bake's .glb (three.js's LoopRepeat: time modulo the clip's length,
    a STEP sampler holding each key until the next) shows at the middle of each frame's time over
    two turns of the loop: the clip's length, and for each time the mesh's position and colour
    (occlusion) with the animation's weights applied."""
    import pygltflib

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    prim = g.meshes[0].primitives[0]
    sampler = g.animations[0].samplers[0]
    keys = gltf_accessor(g, blob, sampler.input)
    weights = gltf_accessor(g, blob, sampler.output).reshape(len(keys), -1)
    length = float(keys.max())
    base_p = gltf_accessor(g, blob, prim.attributes.POSITION)
    base_c = gltf_accessor(g, blob, prim.attributes.COLOR_0)
    targets = [t if isinstance(t, dict) else t.__dict__ for t in prim.targets]
    dp = [gltf_accessor(g, blob, t["POSITION"]) for t in targets]
    dc = [None if t.get("COLOR_0") is None else gltf_accessor(g, blob, t["COLOR_0"]) for t in targets]
    shown = []
    for k in range(2 * frames):
        t = ((k + 0.5) / fps) % length
        w = weights[np.searchsorted(keys, t, side="right") - 1]
        p = base_p + sum(wi * d for wi, d in zip(w, dp, strict=True))
        c = base_c + sum(wi * d for wi, d in zip(w, dc, strict=True) if d is not None)
        shown.append((p, c))
    return {"length": length, "interpolation": sampler.interpolation, "shown": shown}
