"""Mesh files: which files world objects and bake-mesh read (glTF 2.0, OBJ), their triangle
counts from their headers (glTF) or face lines (OBJ), so a file too large is refused before any
of it is parsed, and then loading them (with trimesh) and checking that a renderer can draw what
they hold. vkclouds/scene/meshes.py places, welds and shades them."""

from __future__ import annotations

import json
import logging
import re
import struct
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from vkclouds.errors import ConfigError

MESH_SUFFIXES = (".glb", ".gltf", ".obj")
# triangles of every mesh object of a scene together, before tessellation: a mesh is drawn as one
# tessellation patch a triangle, and its index and vertex buffers stay well inside any device's
# allocation limits
MAX_TRIANGLES = 2_000_000


# a glTF's JSON (the .gltf file, or a .glb's JSON chunk) read before anything is parsed: far more
# than any real asset's scene description, and far less than the memory a hostile one could take
MAX_GLTF_JSON = 64 << 20
# required glTF extensions that change only how a mesh looks, not its geometry: a mesh that
# requires any other (Draco or meshopt compression, GPU instancing, quantized attributes) is
# refused by name rather than loaded wrong
APPEARANCE_EXTENSIONS = ("KHR_materials_", "KHR_texture_", "KHR_lights_punctual", "EXT_texture_webp", "EXT_texture_avif")
# an OBJ is read in blocks of this many bytes, so a file of one huge line is counted in bounded memory
_OBJ_BLOCK = 1 << 20


def count_triangles(path: Path) -> int:
    """The triangles a mesh file draws, read from its header (glTF: every mesh counted once for
    each node of the scene that instances it) or by counting its face lines (OBJ), without
    loading it: a file too large is refused before any of it is parsed."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".obj":
            return _obj_triangles(path)
        doc = _gltf_json(path)
    except OSError as exc:
        raise ConfigError(f"mesh {path}: cannot read it: {exc.strerror or exc}") from None
    except RecursionError:
        raise ConfigError(f"mesh {path}: not a valid {suffix[1:]} file: its JSON is nested too deeply") from None
    except (ValueError, UnicodeDecodeError, struct.error) as exc:
        raise ConfigError(f"mesh {path}: not a valid {suffix[1:]} file: {exc}") from None
    required = doc.get("extensionsRequired", [])
    unsupported = [str(e) for e in (required if isinstance(required, list) else [required]) if not str(e).startswith(APPEARANCE_EXTENSIONS)]
    if unsupported:
        raise ConfigError(
            f"mesh {path}: requires {', '.join(unsupported)}, which is not supported (its geometry must be read through it): "
            "export it without mesh compression or instancing"
        )
    try:
        per_mesh = [_mesh_triangles(mesh, doc.get("accessors", [])) for mesh in _list(doc, "meshes")]
        return _instanced(doc, per_mesh)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"mesh {path}: not a valid glTF file: {exc}") from None


def _list(doc: dict, key: str) -> list:
    value = doc.get(key, [])
    if not isinstance(value, list):
        raise ValueError(f'"{key}" is not an array')
    return value


def _mesh_triangles(mesh, accessors) -> int:
    if not isinstance(mesh, dict):
        raise ValueError("a mesh is not an object")
    total = 0
    for prim in mesh.get("primitives", []):
        if not isinstance(prim, dict):
            raise ValueError("a primitive is not an object")
        mode = prim.get("mode", 4)
        if mode not in (4, 5, 6):
            continue
        try:
            acc = accessors[prim["indices"]] if "indices" in prim else accessors[prim["attributes"]["POSITION"]]
        except (KeyError, IndexError, TypeError):
            raise ValueError("a primitive names a missing accessor") from None
        n = int(acc["count"])
        total += n // 3 if mode == 4 else max(n - 2, 0)
    return total


def _instanced(doc: dict, per_mesh: list) -> int:
    """Triangles over the node tree of the scene a loader shows (``scene``, else the first; with
    no scenes, every node; with no nodes, every mesh once): a mesh counts once per node that
    instances it, a node once per path to it."""
    nodes = _list(doc, "nodes")
    if not nodes:
        return sum(per_mesh)
    scenes = _list(doc, "scenes")
    if scenes:
        scene = scenes[int(doc.get("scene", 0))]
        todo = list(scene.get("nodes", [])) if isinstance(scene, dict) else []
    else:
        todo = list(range(len(nodes)))
    total, visits = 0, 0
    while todo:
        node = nodes[int(todo.pop())]
        if not isinstance(node, dict):
            raise ValueError("a node is not an object")
        if "mesh" in node:
            total += per_mesh[int(node["mesh"])]
        visits += 1
        if visits > 10 * len(nodes) + 100_000:  # a tree visits each node once; a cycle never ends
            raise ValueError(f"its {len(nodes):,} nodes are visited more than {visits - 1:,} times: a cycle in the node tree")
        todo += list(node.get("children", []))
    return total


def _gltf_json(path: Path) -> dict:
    with path.open("rb") as f:
        head = f.read(20)
        if path.suffix.lower() == ".glb" or head[:4] == b"glTF":
            if len(head) < 20 or head[:4] != b"glTF":
                raise ValueError("no glTF binary header")
            length, kind = struct.unpack("<I4s", head[12:20])
            if kind != b"JSON":
                raise ValueError("the first chunk is not JSON")
            if length > MAX_GLTF_JSON:
                raise ValueError(f"its JSON chunk is {length:,} bytes, more than the {MAX_GLTF_JSON:,} this reads")
            doc = json.loads(f.read(length))
        else:
            rest = f.read(MAX_GLTF_JSON + 1 - len(head))
            if len(head) + len(rest) > MAX_GLTF_JSON:
                raise ValueError(f"its JSON is more than the {MAX_GLTF_JSON:,} bytes this reads")
            doc = json.loads(head + rest)
    if not isinstance(doc, dict):
        raise ValueError("the JSON is not an object")
    return doc


_LINE_END = re.compile(rb"[\r\n]")


def _tokens(text: bytes) -> int:
    """Blank-separated tokens in ``text``, counted without making them (a bounded copy: bytes)."""
    a = np.frombuffer(text, np.uint8)
    blank = (a == 32) | ((a >= 9) & (a <= 13))
    return int(np.count_nonzero(~blank[1:] & blank[:-1])) + int(len(a) > 0 and not blank[0])


def _obj_triangles(path: Path) -> int:
    """Triangles of an OBJ's face lines ("f" first on the line, after any blanks; a polygon of n
    corners is n - 2), whatever its line endings (LF, CRLF or CR alone), read in blocks: a line
    longer than a block keeps its count of corners, not its bytes, so memory stays bounded."""
    total, carry, extra, face = 0, b"", 0, None
    with path.open("rb") as f:
        while block := f.read(_OBJ_BLOCK):
            lines = _LINE_END.split(carry + block)
            carry = lines.pop()  # the line the block ends inside
            if lines:
                total += _face_triangles(lines[0], extra, face)  # the carried line, ended
                extra, face = 0, None
                total += sum(_face_triangles(line) for line in lines[1:])
            if len(carry) > _OBJ_BLOCK:
                head = carry[:256].split(None, 1)
                if face is None and head:
                    face = head[0] == b"f"
                keep = b"" if carry[-1:].isspace() else carry[-256:].rsplit(None, 1)[-1][-64:]  # a token the next block may go on with
                extra += _tokens(carry) - (1 if keep else 0)
                carry = keep
    return total + _face_triangles(carry, extra, face)


def _face_triangles(line: bytes, extra: int = 0, face: bool | None = None) -> int:
    parts = line.split()
    if face is None:
        face = bool(parts) and parts[0] == b"f"
    return max(len(parts) + extra - 3, 0) if face else 0


def check_mesh_file(path: Path, budget: int = MAX_TRIANGLES) -> int:
    """ConfigError unless ``path`` is a readable glTF/OBJ file of at most ``budget`` triangles;
    returns its triangle count."""
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(f"mesh {path}: not a mesh file this reads ({', '.join(MESH_SUFFIXES)})")
    if not path.is_file():
        raise ConfigError(f"mesh {path}: no such file" if not path.exists() else f"mesh {path}: not a regular file")
    n = count_triangles(path)
    if n == 0:
        raise ConfigError(f"mesh {path}: it holds no triangles")
    if n > budget:
        raise ConfigError(f"mesh {path}: {n:,} triangles, more than the {budget:,} a scene's meshes may hold together")
    return n


@dataclass(frozen=True)
class Mesh:
    """Triangles in the object's own space: ``positions`` [n, 3] float64, ``faces`` [m, 3]
    int64 and the file's own ``normals`` [n, 3] (None where it has none)."""

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None


def load_mesh_file(path: Path) -> Mesh:
    """A glTF 2.0 or OBJ file as one mesh (a glTF scene's nodes placed by their transforms)."""
    key = path.resolve()
    st = key.stat()
    return _load(str(key), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=16)
def _load(path: str, _mtime: int, _size: int) -> Mesh:
    import trimesh  # a base dependency; imported here, it costs nothing to scenes without meshes

    p = Path(path)
    check_mesh_file(p)
    try:
        # process=False: keep the file's vertices as they are (welding is ours, by position);
        # trimesh's own warnings stay out of the one-line error
        logging.getLogger("trimesh").setLevel(logging.ERROR)
        loaded = trimesh.load(path, process=False)
        parts = _scene_parts(loaded) if isinstance(loaded, trimesh.Scene) else [(loaded, np.eye(4))]
    except Exception as exc:  # trimesh raises many kinds for a broken file
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"mesh {p}: not a valid {p.suffix[1:]} file: {msg}") from None
    parts = [(m, t) for m, t in parts if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    if not parts:
        raise ConfigError(f"mesh {p}: it holds no triangles")
    positions, faces, normals, base = [], [], [], 0
    for m, t in parts:
        t = np.asarray(t, np.float64)
        linear = t[:3, :3]
        cols = np.linalg.norm(linear, axis=0) if np.isfinite(t).all() else np.zeros(3)
        if not cols.all() or abs(np.linalg.det(linear)) < 1e-9 * float(np.prod(cols)):  # (scale-free: a tiny node is no flat one)
            raise ConfigError(f"mesh {p}: a node's transform is not finite or flattens its mesh (a scale of 0 along an axis)")
        v = np.asarray(m.vertices, np.float64).reshape(-1, 3) @ linear.T + np.asarray(t, np.float64)[:3, 3]
        f = np.asarray(m.faces, np.int64).reshape(-1, 3)
        positions.append(v)
        faces.append((f if np.linalg.det(linear) >= 0 else f[:, ::-1]) + base)
        base += len(v)
        # the file's own normals, where it has them (trimesh keeps them in its cache, as its own
        # glTF exporter reads them; asking for vertex_normals otherwise would compute some)
        own = getattr(getattr(m, "_cache", None), "cache", {}).get("vertex_normals")
        if own is not None:
            own = np.asarray(own, np.float64).reshape(-1, 3) @ np.linalg.inv(linear)
            own = own / np.maximum(np.linalg.norm(own, axis=1, keepdims=True), 1e-30)
        normals.append(own)
    own_normals = None if any(n is None for n in normals) else np.concatenate(normals)
    return checked(Mesh(np.concatenate(positions), np.concatenate(faces), own_normals), f"mesh {p}")


def _scene_parts(scene) -> list:
    """(geometry, its world transform) for every node of a trimesh Scene that holds one."""
    out = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        out.append((scene.geometry[name], transform))
    return out


def checked(mesh: Mesh, label: str) -> Mesh:
    """ConfigError for a mesh no renderer can draw: NaN or infinite vertices (in float32, what
    the GPU gets), indices outside its vertices, or no triangles: none at all, or none with an
    area (every one collapses to a point or a line when welded)."""
    if not len(mesh.faces):
        raise ConfigError(f"{label}: it holds no triangles")
    with np.errstate(over="ignore", invalid="ignore"):
        bad = ~np.isfinite(mesh.positions.astype(np.float32)).all(axis=1)
    if bad.any():
        raise ConfigError(
            f"{label}: {int(bad.sum())} vertices are not finite numbers in float32 (NaN, infinite or beyond 3.4e38), the first is vertex {int(np.argmax(bad))}"
        )
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.positions):
        raise ConfigError(f"{label}: a triangle indexes a vertex it does not have")
    if not len(welded_faces(mesh)[1]):
        raise ConfigError(f"{label}: it holds no triangles (all {len(mesh.faces):,} have no area: their corners meet or lie on a line)")
    return mesh


def welded_faces(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices of ``mesh`` merged by position (within a millionth of its size) and its
    faces into them, less those of no area (corners merged, or on a line): (positions, faces,
    source: each vertex's merged one). vkclouds/scene/meshes.py's weld() adds the normals."""
    p = mesh.positions
    extent = float(np.max(np.ptp(p, axis=0))) if len(p) else 1.0
    q = np.round(p / max(extent * 1e-6, 1e-12)).astype(np.int64)
    _, first, source = np.unique(q, axis=0, return_index=True, return_inverse=True)
    source = source.reshape(-1)
    positions = p[first]
    faces = source[mesh.faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    # and those whose corners lie on a line: no area, no normal (a welded mesh has none of them)
    a = positions[faces[:, 0]]
    doubled = np.linalg.norm(np.cross(positions[faces[:, 1]] - a, positions[faces[:, 2]] - a), axis=1)
    return positions, faces[doubled > (extent * 1e-6) ** 2], source
