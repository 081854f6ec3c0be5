"""The cloud sea baked into a fog volume (vkclouds bake-volume, vkclouds/volume_bake.py): its
surface is the one the renderer draws, seen from straight above at several heights and from an
angle; the density is the renderer's fog under that surface; OpenVDB reads back the .npy's values
in the grid's place (y up and z up)."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_one_line_error, cli
from support.exports import vdb_grid_array

from vkclouds import volume_bake
from vkclouds.config import Config, apply_overrides
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera

W, H = 320, 180


def cfg(*sets):
    return apply_overrides(Config(), [f"render.width={W}", f"render.height={H}", "render.msaa=1", *sets]).validate()


def rendered_surface(ctx, c):
    """World points of the sea where the renderer draws it (the depth AOV along each pixel's ray)."""
    s = Scene.open(ctx, c)
    try:
        a = s.render_aovs(c, ("depth", "mask"))
    finally:
        s.close()
    cam = Camera.from_config(c.camera)
    r, up, f = (np.asarray(v, np.float64) for v in cam.basis())
    focal = cam.focal_px(H)
    xs = np.arange(W) + 0.5 - W / 2
    ys = np.arange(H) + 0.5 - H / 2
    d = f[None, None] * focal + xs[None, :, None] * r[None, None] - ys[:, None, None] * up[None, None]
    d /= (d @ f)[..., None]  # unit depth along the axis
    sea = a["mask"][..., 0] > 0.99
    return (np.asarray(cam.position) + d * a["depth"][..., None])[sea]


def bilinear(heights, region, x, z):
    v = region.voxel
    fx = (x - region.lo[0]) / v - 0.5
    fz = (z - region.lo[2]) / v - 0.5
    i, j = np.floor(fx).astype(int), np.floor(fz).astype(int)
    ok = (i >= 0) & (j >= 0) & (i < heights.shape[1] - 1) & (j < heights.shape[0] - 1)
    i, j, tx, tz = i[ok], j[ok], (fx - np.floor(fx))[ok], (fz - np.floor(fz))[ok]
    h = heights
    top = h[j, i] * (1 - tx) + h[j, i + 1] * tx
    bot = h[j + 1, i] * (1 - tx) + h[j + 1, i + 1] * tx
    return top * (1 - tz) + bot * tz, ok


@pytest.mark.parametrize(
    "camera",
    [
        ("0,60,0", "-89.9", "0"),  # straight down from 60 m
        ("0,25,0", "-89.9", "0"),  # ... from 25 m
        ("400,150,-300", "-89.9", "0"),  # ... from 150 m, over the formations' slope
        ("-20,40,-10", "-50", "30"),  # from an angle
        ("5,8,3", "-20", "100"),  # low, over the puffs
    ],
    ids=["down-60m", "down-25m", "down-150m-slope", "oblique", "low"],
)
def test_the_baked_surface_is_the_one_the_renderer_draws(ctx, camera):
    """Where the renderer's geometry carries every layer (its 1 m plane, 40 m around the camera),
    the points it draws lie on the baked surface of 1 m voxels (the plane's cells: the same band
    limit). What differs is the plane's triangles against the bake's bilinear cells, on the
    puffs' slopes."""
    pos, pitch, yaw = camera
    c = cfg(f"camera.position={pos}", "camera.look_at=none", f"camera.pitch={pitch}", f"camera.yaw={yaw}", "render.time=3")
    pts = rendered_surface(ctx, c)
    eye = np.array([float(v) for v in pos.split(",")])
    pts = pts[np.maximum(np.abs(pts[:, 0] - eye[0]), np.abs(pts[:, 2] - eye[2])) < 40.0]
    assert len(pts) > 4000
    lo, hi = pts.min(0) - 3.0, pts.max(0) + 3.0
    region = volume_bake.check_region((lo[0], -60.0, lo[2]), (hi[0], 30.0, hi[2]), 1.0)
    heights = volume_bake.surface_heights(c, region, ctx=ctx)
    want, ok = bilinear(heights, region, pts[:, 0], pts[:, 2])
    err = np.abs(pts[ok, 1] - want)
    relief = np.ptp(pts[ok, 1])
    assert ok.mean() > 0.99 and relief > 5.0, (ok.mean(), relief)
    assert np.median(err) < 0.1 and np.percentile(err, 99) < 1.0, (np.median(err), np.percentile(err, 99), relief)
    # a field 3 m aside is not close: the puffs themselves agree
    aside, ok2 = bilinear(heights, region, pts[:, 0] + 3.0, pts[:, 2])
    assert np.median(np.abs(pts[ok2, 1] - aside)) > 8 * np.median(err)


def test_the_density_is_the_renderers_fog_under_the_surface(ctx):
    c = cfg("fog.band=4", "render.time=1.5")
    region = volume_bake.check_region((-30.0, -45.0, -20.0), (30.0, 10.0, 25.0), 0.5)
    heights = volume_bake.surface_heights(c, region, ctx=ctx)
    density = volume_bake.fog_density(heights, region, c.fog.band)
    assert density.shape == region.shape == (120, 110, 90)
    y = region.centres(1)[None, :, None]
    top = heights.T[:, None, :]
    below = top - y  # metres under the surface
    assert np.all(density[below >= 4.0] == 1.0) and np.all(density[below <= 0.0] == 0.0)
    t = np.clip(1.0 - below / 4.0, 0, 1)  # glsl/include/fog.glsl: 1 - smoothstep(surface - band, surface, y)
    assert np.abs(density - (1 - t * t * (3 - 2 * t))).max() < 1e-5
    assert 0.05 < density.mean() < 0.95 and ((density > 0) & (density < 1)).mean() > 0.01


def test_bake_volume_writes_the_grid_openvdb_reads_back(tmp_path):
    from vkclouds.vdb import openvdb_python, read_vdb

    try:
        openvdb_python()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"OpenVDB's Python module is missing: {exc}")
    args = ["--region", "-20,-40,-10,24,6,30", "--voxel", "0.5", "--time", "2", "--set", "fog.band=5"]
    for name, more in (("r.npy", []), ("r.vdb", []), ("z.vdb", ["--up", "z"])):
        proc = cli("bake-volume", "-o", tmp_path / name, *args, *more)
        assert proc.returncode == 0, proc.stderr
    npy = np.load(tmp_path / "r.npy")  # [z, y, x]
    assert npy.shape == (80, 92, 88) and npy.dtype == np.float32
    for name, up in (("r.vdb", "y"), ("z.vdb", "z")):
        got = read_vdb(str(tmp_path / name))
        (g,) = got["grids"]
        assert g["name"] == "density" and g["class"] == "fog volume" and g["voxel"] == [0.5] * 3
        assert got["meta"]["up"] == up and g["meta"]["fog_band"] == 5.0
        # every voxel's value at its world position: OpenVDB's index -> world, against the .npy
        full = vdb_grid_array(g, (88, 92, 80) if up == "y" else (88, 80, 92))
        if up == "y":
            assert g["origin"] == pytest.approx([-19.75, -39.75, -9.75])
            assert np.array_equal(full, npy.transpose(2, 1, 0))
        else:  # Blender's axes: (x, -z, y); index (i, j, k) at world x, y = -z, z = y
            assert g["origin"] == pytest.approx([-19.75, -29.75, -39.75])
            world = np.asarray(g["origin"])[None] + np.array([[3, 10, 50]]) * 0.5
            x, y, z = world[0, 0], world[0, 2], -world[0, 1]  # back to vkclouds' axes
            i, j, k = round((x + 19.75) / 0.5), round((y + 39.75) / 0.5), round((z + 9.75) / 0.5)
            assert full[3, 10, 50] == npy[k, j, i]
            assert np.array_equal(full, np.transpose(npy.transpose(2, 1, 0)[:, :, ::-1], (0, 2, 1)))
        assert (full == 1).any() and (full == 0).any()


@pytest.mark.parametrize(
    "args,words",
    [
        (["--region", "0,0,0,10,10", "--voxel", "1"], ["--region must be six"]),
        (["--region", "0,0,0,10,-5,10", "--voxel", "1"], ["--region's y range is empty"]),
        (["--region", "0,0,0,10,10,10", "--voxel", "0"], ["--voxel must be a positive size"]),
        (["--region", "0,0,0,10,10,10", "--voxel", "nan"], ["--voxel must be a positive size"]),
        (["--region", "-1e7,-100,-1e6,1e7,100,1e6", "--voxel", "0.001"], ["longer than a grid of int32 coordinates holds"]),
        (["--region", "-5000,-50,-5000,5000,50,5000", "--voxel", "1"], ["needs about", "of memory at its peak", "larger --voxel"]),
    ],
)
def test_bad_regions_are_one_line_before_any_work(tmp_path, args, words):
    proc = cli("bake-volume", "-o", tmp_path / "r.npy", *args)
    assert_one_line_error(proc, 2, words)
    assert not (tmp_path / "r.npy").exists()


def test_an_unwritable_vdb_is_one_line(tmp_path):
    proc = cli("bake-volume", "-o", tmp_path / "missing" / "r.vdb", "--region", "0,0,0,4,4,4", "--voxel", "1")
    assert_one_line_error(proc, 2, ["r.vdb"])
    proc = cli("bake-volume", "-o", tmp_path / "r.tif", "--region", "0,0,0,4,4,4", "--voxel", "1")
    assert_one_line_error(proc, 2, ["not a container bake-volume writes", ".vdb"])


def test_a_bake_of_many_dispatches_is_one_surface(ctx):
    """More points than one dispatch takes (vkclouds/renderer/bake.py's CHUNK): each run of rows
    starts where the one before ended, so the whole bake equals a bake of its last rows alone."""
    from vkclouds.renderer.bake import CHUNK

    c = cfg("render.time=2")
    columns = 1200
    rows = CHUNK // columns + 40  # two dispatches
    whole = volume_bake.check_region((0.0, -1.0, 0.0), (columns * 0.5, 1.0, rows * 0.5), 0.5)
    heights = volume_bake.surface_heights(c, whole, ctx=ctx)
    assert heights.shape == (rows, columns)
    tail = volume_bake.check_region((0.0, -1.0, (rows - 100) * 0.5), (columns * 0.5, 1.0, rows * 0.5), 0.5)
    alone = volume_bake.surface_heights(c, tail, ctx=ctx)
    assert np.abs(heights[-100:] - alone).max() < 1e-4 and np.ptp(alone) > 1.0
