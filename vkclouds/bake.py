"""``vkclouds bake-mesh``: a mesh with the cloud material baked in, for engines that do not run
these shaders. The mesh is welded (vkclouds/scene/meshes.py), its triangles split until no edge
is longer than ``edge`` metres, and every point displaced on the GPU by the function the
tessellated pipeline draws with (glsl/include/mesh.glsl, through glsl/mesh_bake.comp). Written as
glTF 2.0: positions, the displaced surface's smooth normals, the layers' occlusion as vertex
colour; several frames as morph targets (one a frame after the first, with a step animation of
their weights, positions, normals and occlusion) or as a numbered sequence of files.

The animation of N frames at ``fps`` is N / fps long: its last key, at N / fps, holds frame N - 1,
so a player that loops the clip (three.js's LoopRepeat, Blender's cyclic playback) shows every
frame for 1 / fps and comes back to frame 0 after the last, not instead of it."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vkclouds import hostmem
from vkclouds.errors import ConfigError, OutputError
from vkclouds.extras import need
from vkclouds.gpu import Context
from vkclouds.meshfiles import MAX_TRIANGLES, check_mesh_file, load_mesh_file
from vkclouds.renderer.bake import MeshBakePass
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera
from vkclouds.scene.contracts import MESH_STRIDE
from vkclouds.scene.meshes import (
    Mesh,
    builtin_mesh,
    is_watertight,
    longest_edge,
    placed,
    smooth_normals,
    split_long_edges,
    vertex_spacing,
    weld,
)
from vkclouds.writers import atomic_group, atomic_path, check_sequence_pattern, check_writable, is_sequence_pattern, sequence_path

BUILTIN_SHAPES = ("puff", "island", "torus")
BUILTIN_SIZE = 20.0  # metres across a built-in shape is baked at (they are one unit across)
MAX_BAKE_TRIANGLES = 4_000_000


@dataclass(frozen=True)
class Prepared:
    """The welded, split mesh the bake displaces."""

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    watertight: bool  # the input, welded
    edge: float  # its longest edge after splitting (m)
    spacing: np.ndarray | None = None  # each vertex's edge spacing (m; None: from its triangles)


@dataclass(frozen=True)
class Baked:
    positions: list  # [n, 3] float32 a frame
    normals: list
    occlusion: list  # [n] float32 a frame
    faces: np.ndarray  # [m, 3] uint32
    times: list
    watertight: bool
    edge: float
    frame_time: float = 0.0  # how long the last frame shows (s): 1 / fps (0: a single frame)

    def duration(self) -> float:
        """The animation's length: every frame shown for its time, the last one too."""
        return float(self.times[-1] - self.times[0] + self.frame_time)


def source_mesh(source: str, scale) -> Mesh:
    """A built-in shape's name or a mesh file, scaled (a built-in is BUILTIN_SIZE m across at scale 1)."""
    if source in BUILTIN_SHAPES:
        mesh = builtin_mesh(source)
        s = np.asarray(scale, np.float64) * BUILTIN_SIZE
    else:
        path = Path(source)
        check_mesh_file(path, MAX_TRIANGLES)
        mesh = load_mesh_file(path)
        s = np.asarray(scale, np.float64)
    return placed(mesh, s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def prepare(mesh: Mesh, edge: float) -> Prepared:
    if not edge > 0:
        raise ConfigError(f"--edge must be a positive length in metres, got {edge!r}")
    w = weld(mesh)
    pos, faces = split_long_edges(w.positions, w.faces, edge, MAX_BAKE_TRIANGLES)
    return Prepared(pos, smooth_normals(pos, faces), faces, is_watertight(w.faces), longest_edge(pos, faces))


def bake(prepared: Prepared, cfg, times, *, share: float = 1.0, ctx=None, use_cache: bool = True, frame_time: float | None = None) -> Baked:
    """Displace ``prepared`` at each of ``times`` with ``cfg``'s noise, layers and scroll.
    ``frame_time``: how long each frame shows (default: the mean spacing of ``times``)."""
    points = np.zeros((len(prepared.positions), MESH_STRIDE.value), np.float32)
    points[:, 0:3] = prepared.positions
    points[:, 3:6] = prepared.normals
    points[:, 6] = share
    points[:, 7] = vertex_spacing(prepared.positions, prepared.faces) if prepared.spacing is None else prepared.spacing
    # a small target: only the renderer's noise volume and uniforms are used
    small = replace(cfg, render=replace(cfg.render, width=16, height=16, msaa=1), objects=())
    own = ctx is None
    ctx = Context() if own else ctx
    scene = None
    try:
        scene = Scene.open(ctx, small, use_cache=use_cache)
        pass_ = MeshBakePass(ctx, scene.renderer, len(cfg.clouds.layers), cfg.clouds.aperiodic)
        try:
            camera = Camera.from_config(small.camera)
            out_p, out_n, out_o = [], [], []
            for t in times:
                frame_cfg = replace(small, render=replace(small.render, time=float(t)))
                res = pass_.run(frame_cfg, camera, points)
                p = res[:, :3].astype(np.float32)
                out_p.append(p)
                out_n.append(smooth_normals(p.astype(np.float64), prepared.faces).astype(np.float32))
                out_o.append(res[:, 3].astype(np.float32))
        finally:
            pass_.close()
    finally:
        if scene is not None:
            scene.close()
        if own:
            ctx.close()
    times = [float(t) for t in times]
    if frame_time is None:
        frame_time = (times[-1] - times[0]) / (len(times) - 1) if len(times) > 1 else 0.0
    return Baked(out_p, out_n, out_o, prepared.faces.astype(np.uint32), times, prepared.watertight, prepared.edge, float(frame_time))


# ------------------------------------------------------------------------------ glTF out


def _view(g, pg, blob: bytearray, data: np.ndarray, target: int | None = None) -> int:
    """``data`` appended to the binary chunk (4-byte aligned) as a buffer view; its index."""
    while len(blob) % 4:
        blob.append(0)
    offset = len(blob)
    raw = np.ascontiguousarray(data).tobytes()
    blob.extend(raw)
    g.bufferViews.append(pg.BufferView(buffer=0, byteOffset=offset, byteLength=len(raw), target=target))
    return len(g.bufferViews) - 1


def _accessor(g, pg, blob: bytearray, data: np.ndarray, kind: str, target: int | None, with_bounds: bool = False) -> int:
    comp = {np.dtype(np.float32): pg.FLOAT, np.dtype(np.uint32): pg.UNSIGNED_INT}[data.dtype]
    acc = pg.Accessor(bufferView=_view(g, pg, blob, data, target), componentType=comp, count=int(data.shape[0]), type=kind)
    if with_bounds:
        acc.min = [float(v) for v in np.atleast_1d(data.min(axis=0))]
        acc.max = [float(v) for v in np.atleast_1d(data.max(axis=0))]
    g.accessors.append(acc)
    return len(g.accessors) - 1


def _step_weights(g, pg, blob: bytearray, frames: int) -> int:
    """The weights of a step animation over ``frames`` frames and its end key (key 0 the mesh
    itself, key k < ``frames`` target k - 1 alone at weight 1, the end key the last frame's
    again): (``frames`` + 1) x (``frames`` - 1) numbers, all 0 but one a key after the first, so a
    sparse accessor (zeros, and the ones at their places) holds them in 8 bytes a key instead of
    4 x (frames - 1)."""
    targets = frames - 1
    rows = np.arange(1, frames + 1, dtype=np.uint32)
    which = np.minimum(rows, targets) - 1  # the end key repeats the last target
    at = _view(g, pg, blob, rows * targets + which)
    ones = _view(g, pg, blob, np.ones(len(rows), np.float32))
    sparse = pg.Sparse(
        count=len(rows),
        indices=pg.AccessorSparseIndices(bufferView=at, componentType=pg.UNSIGNED_INT),
        values=pg.AccessorSparseValues(bufferView=ones),
    )
    # no buffer view (all zeros but the sparse ones), so no byteOffset either
    g.accessors.append(pg.Accessor(byteOffset=None, componentType=pg.FLOAT, count=(frames + 1) * targets, type=pg.SCALAR, sparse=sparse))
    return len(g.accessors) - 1


def gltf_bytes(baked: Baked, frames: slice | None = None, name: str = "clouds") -> bytes:
    """A .glb of ``baked``: its first frame (of ``frames``) as the mesh, the others as morph
    targets (positions, normals, occlusion) with a step animation of their weights, ending a
    frame's time after the last frame starts."""
    pg = need("pygltflib", "bake-mesh")
    idx = list(range(len(baked.positions)))[frames or slice(None)]
    g = pg.GLTF2(asset=pg.Asset(version="2.0", generator="vkclouds bake-mesh"))
    blob = bytearray()
    first = idx[0]

    def colour(k: int) -> np.ndarray:  # occlusion as an opaque grey
        col = np.repeat(baked.occlusion[k][:, None], 4, axis=1)
        col[:, 3] = 1.0
        return np.ascontiguousarray(col, np.float32)

    col = colour(first)
    attrs = pg.Attributes(
        POSITION=_accessor(g, pg, blob, baked.positions[first], pg.VEC3, pg.ARRAY_BUFFER, True),
        NORMAL=_accessor(g, pg, blob, baked.normals[first], pg.VEC3, pg.ARRAY_BUFFER),
        COLOR_0=_accessor(g, pg, blob, col, pg.VEC4, pg.ARRAY_BUFFER),
    )
    indices = _accessor(g, pg, blob, baked.faces.reshape(-1), pg.SCALAR, pg.ELEMENT_ARRAY_BUFFER)
    targets = []
    for k in idx[1:]:
        dp = (baked.positions[k] - baked.positions[first]).astype(np.float32)
        dn = (baked.normals[k] - baked.normals[first]).astype(np.float32)
        dc = colour(k) - col  # morphed COLOR_0: three.js plays it; Blender's importer keeps frame 0's
        targets.append(
            pg.Attributes(
                POSITION=_accessor(g, pg, blob, dp, pg.VEC3, pg.ARRAY_BUFFER, True),
                NORMAL=_accessor(g, pg, blob, dn, pg.VEC3, pg.ARRAY_BUFFER),
                COLOR_0=_accessor(g, pg, blob, dc, pg.VEC4, pg.ARRAY_BUFFER),
            )
        )
    prim = pg.Primitive(attributes=attrs, indices=indices, mode=pg.TRIANGLES, targets=targets or None)
    mesh = pg.Mesh(name=name, primitives=[prim])
    if targets:
        mesh.weights = [0.0] * len(targets)
        mesh.extras = {"targetNames": [f"t={baked.times[k]:g}" for k in idx[1:]]}
    g.meshes.append(mesh)
    g.nodes.append(pg.Node(mesh=0, name=name))
    g.scenes.append(pg.Scene(nodes=[0]))
    g.scene = 0
    if targets:
        t0 = baked.times[first]
        step = baked.frame_time if baked.frame_time > 0 else (baked.times[idx[-1]] - t0) / (len(idx) - 1)
        times = np.array([baked.times[k] - t0 for k in idx] + [baked.times[idx[-1]] - t0 + step], np.float32)
        inp = _accessor(g, pg, blob, times, pg.SCALAR, None, True)
        out = _step_weights(g, pg, blob, len(idx))
        g.animations.append(
            pg.Animation(
                name="clouds",
                samplers=[pg.AnimationSampler(input=inp, output=out, interpolation="STEP")],
                channels=[pg.AnimationChannel(sampler=0, target=pg.AnimationChannelTarget(node=0, path="weights"))],
            )
        )
    while len(blob) % 4:
        blob.append(0)
    g.buffers.append(pg.Buffer(byteLength=len(blob)))
    g.set_binary_blob(bytes(blob))
    return b"".join(g.save_to_bytes())


GLB_MAX_BYTES = 2**32 - 1  # a .glb's length is a uint32 of its header
_GLB_PER_TARGET = 1024  # the JSON of a morph target: its accessors and buffer views (measured about 600 bytes)


def glb_size(vertices: int, triangles: int, frames: int) -> int:
    """The bytes of the .glb gltf_bytes() writes for ``frames`` frames (the mesh and a morph target
    for each frame after the first: positions, normals, occlusion; a key of 8 bytes each), to
    within the JSON's length."""
    base = vertices * (12 + 12 + 16) + triangles * 12 + 4096
    return base + 16 + (frames - 1) * (vertices * 40 + _GLB_PER_TARGET + 12)


def check_bake_size(prepared: Prepared, frames: int, sequence: bool) -> None:
    """Before any GPU work: refuse a bake whose frames cannot be held in memory (hostmem) or
    whose one .glb would pass the container's 4 GiB, with the figures."""
    v, f = len(prepared.positions), len(prepared.faces)
    if not sequence and frames > 1:
        size = glb_size(v, f, frames)
        if size > GLB_MAX_BYTES:
            per = glb_size(v, f, 2) - glb_size(v, f, 1)
            most = 1 + (GLB_MAX_BYTES - glb_size(v, f, 1)) // per
            raise OutputError(
                f"{frames} frames of {v:,} vertices as morph targets make a .glb of about {size / 2**30:.1f} GB, past binary glTF's 4 GiB: "
                f"bake at most {most:,} frames into one file, or give --sequence (one file a frame)"
            )
    hostmem.check_fits(
        hostmem.bake_bytes(v, frames, morph=not sequence and frames > 1),
        f"baking {frames} frames of {v:,} vertices",
        "bake fewer --frames, a coarser --edge, or --sequence" if not sequence else "bake fewer --frames or a coarser --edge",
    )


def output_names(out: str, sequence: bool, frames: int) -> list[str]:
    """The files ``write_baked`` writes for ``frames`` frames, checked before any work: a .glb, a
    folder that exists and can be written, and with ``sequence`` a pattern by capture's rules
    (one frame field: ``{frame}``, ``{frame:04d}`` or ``%04d``; a plain name is numbered
    ``NAME_%04d.glb``). OutputError or ConfigError otherwise."""
    if Path(out).suffix.lower() != ".glb":
        raise ConfigError(f"bake-mesh writes binary glTF: give an output ending in .glb, got {out}")
    if not sequence:
        check_writable(out)
        return [out]
    pattern = out if is_sequence_pattern(out) else str(Path(out).with_name(Path(out).stem.replace("%", "%%") + "_%04d.glb"))
    check_sequence_pattern(pattern, frames, kind=None)
    return [sequence_path(pattern, i) for i in range(frames)]


def write_baked(baked: Baked, out: str, sequence: bool = False) -> list[str]:
    """``out`` (.glb): every frame in one file (morph targets), or with ``sequence`` one file a
    frame (``out`` a pattern such as ``puff_%04d.glb``, or ``out``'s stem numbered so)."""
    names = output_names(out, sequence, len(baked.positions))
    if not sequence:
        with atomic_path(out) as tmp:
            tmp.write_bytes(gltf_bytes(baked))
        return names
    with atomic_group():
        for i, name in enumerate(names):
            with atomic_path(name) as tmp:
                tmp.write_bytes(gltf_bytes(baked, slice(i, i + 1)))
    return names
