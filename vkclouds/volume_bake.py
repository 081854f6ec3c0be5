"""``vkclouds bake-volume``: the cloud sea in a box, baked into a fog volume for path tracers and
DCC tools (OpenVDB: vkclouds/vdb.py; or .npy). The surface's height over the box is the sea's own
function on the GPU (glsl/sea_bake.comp, vkclouds/renderer/bake.py), band-limited to the voxel;
a voxel's density is the renderer's fog under the surface (glsl/include/fog.glsl): 1 from
``fog.band`` below the surface down, falling smoothly to 0 at the surface, 0 above it.

The grid's voxel (i, j, k) has its centre at (x0, y0, z0) + (i + 1/2, j + 1/2, k + 1/2) x voxel in
vkclouds' world (y up). ``up="z"`` writes it in a z-up world as Blender's (x, -z, y), as
Blender's glTF importer turns a y-up scene."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vkclouds import hostmem
from vkclouds.errors import ConfigError, OutputError
from vkclouds.renderer.bake import SeaBakePass
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera
from vkclouds.vdb import Grid, openvdb_python, write_vdb
from vkclouds.writers import check_writable, write_npy

MAX_SIDE = 2**31 - 1  # voxels along an axis: OpenVDB's coordinates are int32
PER_VOXEL = 18  # bytes a voxel at the peak, measured: 12 here (the density and its temporaries), then 4 held while OpenVDB's process takes 10
CONTAINERS = (".vdb", ".npy")


@dataclass(frozen=True)
class Region:
    """The box (world metres, y up) and its voxel."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    voxel: float

    @property
    def shape(self) -> tuple[int, int, int]:
        """Voxels along x, y, z: the box's extent over the voxel, rounded up."""
        return tuple(max(1, math.ceil((b - a) / self.voxel - 1e-9)) for a, b in zip(self.lo, self.hi, strict=True))

    @property
    def voxels(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    def centres(self, axis: int) -> np.ndarray:
        return self.lo[axis] + (np.arange(self.shape[axis]) + 0.5) * self.voxel


def parse_region(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """--region X0,Y0,Z0,X1,Y1,Z1 (metres): six finite numbers, each upper bound above its lower."""
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError:
        vals = []
    if len(vals) != 6 or not all(math.isfinite(v) and abs(v) <= 1e7 for v in vals):
        raise ConfigError(f"--region must be six comma-separated finite numbers X0,Y0,Z0,X1,Y1,Z1 (metres, at most 1e7), got {text!r}")
    lo, hi = tuple(vals[:3]), tuple(vals[3:])
    for axis, a, b in zip("xyz", lo, hi, strict=True):
        if not b > a:
            raise ConfigError(f"--region's {axis} range is empty: {a:g} to {b:g} (give X0,Y0,Z0 below X1,Y1,Z1)")
    return lo, hi


def check_region(lo, hi, voxel: float) -> Region:
    """The region, or a one-line error before any GPU work: a voxel that is not a positive
    length, more voxels than a grid holds, or than this host's memory (estimated up front)."""
    if not (isinstance(voxel, (int, float)) and math.isfinite(voxel) and voxel > 0):
        raise ConfigError(f"--voxel must be a positive size in metres, got {voxel!r}")
    region = Region(tuple(lo), tuple(hi), float(voxel))
    nx, ny, nz = region.shape
    n = nx * ny * nz
    what = f"a {nx} x {ny} x {nz} volume ({n:,} voxels of {voxel:g} m)"
    if max(nx, ny, nz) > MAX_SIDE:
        raise ConfigError(
            f"{what} is longer than a grid of int32 coordinates holds ({MAX_SIDE:,} voxels a side): give a larger --voxel or a smaller --region"
        )
    hostmem.check_fits(n * PER_VOXEL, what, "give a larger --voxel or a smaller --region")
    return region


def check_output(path: str) -> str:
    """The container of ``path`` (.vdb or .npy), or OutputError before any work; OpenVDB is
    checked there too for a .vdb."""
    ext = Path(path).suffix.lower()
    if ext not in CONTAINERS:
        got = f"'{ext}' is not a container bake-volume writes" if ext else "the name has no extension to tell the container"
        raise OutputError(f"cannot write a baked volume to {path}: {got}; use .vdb (OpenVDB) or .npy")
    check_writable(path)
    if ext == ".vdb":
        openvdb_python()
    return ext


def surface_heights(cfg, region: Region, *, ctx, use_cache: bool = True) -> np.ndarray:
    """[nz, nx] float32: the cloud surface's world y above each voxel column's centre, at
    ``cfg``'s render.time."""
    small = replace(cfg, render=replace(cfg.render, width=16, height=16, msaa=1), objects=())
    nx, _, nz = region.shape
    scene = Scene.open(ctx, small, use_cache=use_cache)
    try:
        bake = SeaBakePass(ctx, scene.renderer, small)
        try:
            origin = (region.lo[0] + 0.5 * region.voxel, region.lo[2] + 0.5 * region.voxel)
            return bake.run(small, Camera.from_config(small.camera), origin, region.voxel, nx, nz)
        finally:
            bake.close()
    finally:
        scene.close()


def fog_density(heights: np.ndarray, region: Region, band: float) -> np.ndarray:
    """[nx, ny, nz] float32 (OpenVDB's index order): 1 - smoothstep(surface - band, surface, y)
    at each voxel's centre, as glsl/include/fog.glsl fades geometry under the surface."""
    y = region.centres(1).astype(np.float32)[None, :, None]
    top = heights.T.astype(np.float32)[:, None, :]  # [nx, 1, nz]
    t = np.clip((y - (top - band)) / np.float32(band), 0.0, 1.0)
    t *= t * (3.0 - 2.0 * t)  # (in place: the smoothstep of t)
    np.subtract(1.0, t, out=t)
    return t


def z_up(density: np.ndarray, region: Region) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The volume in a z-up world (x, -z, y): its array and its first voxel's centre there."""
    out = np.ascontiguousarray(np.transpose(density[:, :, ::-1], (0, 2, 1)))
    nz = region.shape[2]
    v = region.voxel
    first = (region.lo[0] + 0.5 * v, -(region.lo[2] + (nz - 0.5) * v), region.lo[1] + 0.5 * v)
    return out, first


def write_baked_volume(path: str, density: np.ndarray, region: Region, cfg, up: str = "y") -> str:
    """``density`` ([nx, ny, nz]) into ``path``: a .vdb fog volume grid named ``density``, or a
    .npy of [z, y, x] (the noise export's order). Returns a line saying what was written."""
    ext = check_output(path)
    if ext == ".npy":
        write_npy(path, np.ascontiguousarray(density.transpose(2, 1, 0)))
        return "float32 [z, y, x] density, y up"
    v = region.voxel
    if up == "z":
        data, first = z_up(density, region)
    else:
        data, first = density, tuple(lo + 0.5 * v for lo in region.lo)
    meta = {
        "region": [*region.lo, *region.hi],
        "up": up,
        "time": float(cfg.render.time),
        "fog_band": float(cfg.fog.band),
        "plane_height": float(cfg.clouds.height),
    }
    write_vdb(path, [Grid("density", data, v, first, fog=True, meta=meta)], {"generator": "vkclouds bake-volume", **meta})
    return f"fog volume 'density', {up} up"
