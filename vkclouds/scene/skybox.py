"""Skyboxes for engines: the six rendered cube faces rearranged as an engine samples them, and
equirectangular panoramas centred where that engine centres them (pure numpy).

The renderer's faces follow the Vulkan / KTX2 cube-map convention (the spec's face selection
over our right-handed, y-up world: vkclouds/scene/camera.py CUBE_FACES). An engine looks a cube
map up with a vector in *its* world (three.js flips x; Unity's world is left-handed, +z
forward; Unreal's is left-handed, z up), through the same face selection. So a face texel the
engine reads with lookup vector ``c`` must hold our world's direction ``M c``: ``M`` is a
signed permutation, so each face is a pure rearrangement of rendered texels (no resampling).
Panoramas differ only by where longitude starts and which way it runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vkclouds.errors import ConfigError
from vkclouds.scene.camera import CUBE_FACES, cube_lookup


@dataclass(frozen=True)
class Convention:
    name: str
    to_world: tuple  # M: our world's direction of the engine's cube lookup vector (rows)
    centre: tuple  # our world's direction at a panorama's centre column
    right: tuple  # ... a quarter turn to the right of it
    what: str  # the README's line


CONVENTIONS = {
    c.name: c
    for c in (
        Convention(
            "vulkan",
            ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
            (0, 0, -1),
            (1, 0, 0),
            "the Vulkan/KTX2 (and OpenGL, D3D) face order and orientation over our world (y up, -z ahead); panorama centre -z (the default camera's view)",
        ),
        Convention(
            "three",
            ((-1, 0, 0), (0, 1, 0), (0, 0, 1)),
            (1, 0, 0),
            (0, 0, 1),
            "three.js samples a CubeTexture at (-x, y, z) (flipEnvMap): faces mirrored left-right and +x/-x swapped; equirectUv centres +x",
        ),
        Convention(
            "unity",
            ((1, 0, 0), (0, 1, 0), (0, 0, -1)),
            (1, 0, 0),
            (0, 0, 1),
            "Unity's world is left-handed with +z ahead (our -z): +z and -z faces swapped and every face mirrored to match; Skybox/Panoramic centres +x",
        ),
        Convention(
            "unreal",
            ((0, 1, 0), (0, 0, 1), (-1, 0, 0)),
            (-1, 0, 0),
            (0, 0, -1),
            "Unreal's world is left-handed, x ahead (our -z), y right, z up: faces re-chosen and turned; its long-lat import centres -y (our -x) with +x ahead to the right",
        ),
        Convention(
            "godot",
            ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
            (0, 0, 1),
            (-1, 0, 0),
            "Godot 4's world and cube maps are ours; PanoramaSkyMaterial centres +z (behind the default camera)",
        ),
    )
}


def convention(name: str) -> Convention:
    if name not in CONVENTIONS:
        raise ConfigError(f"unknown convention {name!r}: choose from {', '.join(CONVENTIONS)}")
    return CONVENTIONS[name]


def face_directions(size: int) -> np.ndarray:
    """[6, size, size, 3]: the lookup vector through each texel centre of each face (+X -X +Y
    -Y +Z -Z), rows top-down, by the spec's face selection (the inverse of cube_lookup)."""
    c = (np.arange(size) + 0.5) / size * 2 - 1
    s, t = np.meshgrid(c, c)  # s along a row, t down the rows
    out = np.empty((6, size, size, 3))
    for i, (_, r, u, f) in enumerate(CUBE_FACES):
        out[i] = s[..., None] * np.asarray(r, float) - t[..., None] * np.asarray(u, float) + np.asarray(f, float)
    return out


def engine_faces(faces: list[np.ndarray], name: str) -> list[np.ndarray]:
    """The six rendered faces (+X -X +Y -Y +Z -Z, our world) rearranged so that engine ``name``
    sampling its cube map with its own world's direction finds our world's picture there."""
    conv = convention(name)
    if name == "vulkan" or conv.to_world == CONVENTIONS["vulkan"].to_world:
        return list(faces)
    size = faces[0].shape[0]
    world = face_directions(size) @ np.asarray(conv.to_world, float).T
    face, s, t = cube_lookup(world)
    x = np.clip(np.floor(s * size).astype(int), 0, size - 1)
    y = np.clip(np.floor(t * size).astype(int), 0, size - 1)
    cube = np.stack(faces)
    return [np.ascontiguousarray(cube[face[i], y[i], x[i]]) for i in range(6)]


def panorama_directions(width: int) -> np.ndarray:
    """[width / 2, width, 3]: our world's direction through each pixel centre of a panorama in the
    default (vulkan) convention: the centre column looks down -z, +90 degrees (right) +x, the
    top row up."""
    h = width // 2
    lon = ((np.arange(width) + 0.5) / width * 2 - 1) * np.pi
    lat = (0.5 - (np.arange(h) + 0.5) / h) * np.pi
    lon, lat = np.meshgrid(lon, lat)
    return np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), -np.cos(lon) * np.cos(lat)], axis=-1)


def panorama(faces: list[np.ndarray], width: int, name: str = "vulkan") -> np.ndarray:
    """An equirectangular (width x width/2) panorama sampled bilinearly from the rendered cube
    faces, centred as engine ``name`` centres its panoramas; uint8 faces give uint8 (rounded),
    float faces float32 (linear, unclipped)."""
    conv = convention(name)
    d = panorama_directions(width)  # in a frame where the centre is -z and the right +x
    right, centre = np.asarray(conv.right, float), np.asarray(conv.centre, float)
    up = np.array([0.0, 1.0, 0.0])
    d = d[..., :1] * right + d[..., 1:2] * up - d[..., 2:3] * centre
    face, s, t = cube_lookup(d)
    size = faces[0].shape[0]
    cube = np.stack([f.astype(np.float32) for f in faces])
    x = np.clip(s * size - 0.5, 0, size - 1)
    y = np.clip(t * size - 0.5, 0, size - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, size - 1), np.minimum(y0 + 1, size - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    c = (
        cube[face, y0, x0] * (1 - fx) * (1 - fy)
        + cube[face, y0, x1] * fx * (1 - fy)
        + cube[face, y1, x0] * (1 - fx) * fy
        + cube[face, y1, x1] * fx * fy
    )
    if faces[0].dtype.kind == "f":
        return c.astype(np.float32)
    return np.clip(c + 0.5, 0, 255).astype(np.uint8)
