"""Mesh files before they are loaded: which files world objects and bake-mesh read (glTF 2.0,
OBJ), and their triangle counts from their headers (glTF) or face lines (OBJ), so a file too large
is refused before any of it is parsed (vkclouds/scene/meshes.py loads them)."""

from __future__ import annotations

import json
import re
import struct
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
            doc = json.loads(f.read(length))
        else:
            doc = json.loads(head + f.read())
    if not isinstance(doc, dict):
        raise ValueError("the JSON is not an object")
    return doc


def _obj_triangles(path: Path) -> int:
    total = 0
    with path.open("rb") as f:
        for line in f:
            if line.startswith(b"f ") or line.startswith(b"f\t"):
                total += max(len(line.split()) - 3, 0)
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
