"""Mesh files before they are loaded: which files world objects and bake-mesh read (glTF 2.0,
OBJ), and their triangle counts from their headers (glTF) or face lines (OBJ), so a file too large
is refused before any of it is parsed (vkclouds/scene/meshes.py loads them)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

from vkclouds.errors import ConfigError

MESH_SUFFIXES = (".glb", ".gltf", ".obj")
# triangles of every mesh object of a scene together, before tessellation: a mesh is drawn as one
# tessellation patch a triangle, and its index and vertex buffers stay well inside any device's
# allocation limits
MAX_TRIANGLES = 2_000_000


def count_triangles(path: Path) -> int:
    """The triangles a mesh file holds, read from its header (glTF) or by counting its face
    lines (OBJ), without loading it: a file too large is refused before any of it is parsed."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".obj":
            return _obj_triangles(path)
        doc = _gltf_json(path)
    except OSError as exc:
        raise ConfigError(f"mesh {path}: cannot read it: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError, struct.error) as exc:
        raise ConfigError(f"mesh {path}: not a valid {suffix[1:]} file: {exc}") from None
    accessors = doc.get("accessors", [])
    total = 0
    try:
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                mode = prim.get("mode", 4)
                if mode not in (4, 5, 6):
                    continue
                if "indices" in prim:
                    n = int(accessors[prim["indices"]]["count"])
                else:
                    n = int(accessors[prim["attributes"]["POSITION"]]["count"])
                total += n // 3 if mode == 4 else max(n - 2, 0)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise ConfigError(f"mesh {path}: not a valid glTF file: a primitive names a missing accessor ({exc})") from None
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
