"""Render passes for compositors (AOVs): linear depth, the geometric world normal and the mask,
from the CLI as one multi-layer OpenEXR and from the Python API as arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vkclouds.config import Config, apply_overrides
from vkclouds.presets import load_preset
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera

W, H = 320, 180


def cfg(*sets, base=None, w=W, h=H):
    return apply_overrides(base or Config(), [f"render.width={w}", f"render.height={h}", "render.msaa=1", *sets]).validate()


def down(height):
    return [f"camera.position=0,{height},0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89.9"]


def passes(ctx, c, names=("depth", "normal", "mask")):
    s = Scene.open(ctx, c)
    try:
        beauty = s.render(c)
        return beauty, s.render_aovs(c, names), s.last_frame
    finally:
        s.close()


def rays(c):
    """Unit view rays through the pixel centres, [H, W, 3]."""
    cam = Camera.from_config(c.camera)
    r, up, f = (np.asarray(v, np.float64) for v in cam.basis())
    h = c.render.height
    focal = cam.focal_px(h)
    xs = np.arange(c.render.width) + 0.5 - c.render.width / 2
    ys = np.arange(h) + 0.5 - h / 2
    d = f[None, None] * focal + xs[None, :, None] * r[None, None] - ys[:, None, None] * up[None, None]
    return d / np.linalg.norm(d, axis=2, keepdims=True), f


def test_depth_is_metres_along_the_view_from_straight_above(ctx):
    c = cfg(*down(100))
    _, a, frame = passes(ctx, c)
    depth, mask = a["depth"], a["mask"]
    bound = float(frame.uniforms["displacement_bound"])
    sea = mask[..., 0] > 0.99
    assert sea.mean() > 0.99
    assert np.all(np.abs(depth[sea] - 100.0) <= bound + 0.5), (depth[sea].min(), depth[sea].max(), bound)
    assert depth[sea].std() > 0.2  # the relief is in it


def test_the_normal_is_the_surface_the_depth_describes(ctx):
    """World points rebuilt from the depth give, by finite differences, the normal pass's
    normals (the geometric ones: median agreement within a few degrees)."""
    c = cfg("camera.position=0,40,0", "camera.look_at=none", "camera.yaw=20", "camera.pitch=-50", w=480, h=270)
    _, a, _ = passes(ctx, c)
    ray, forward = rays(c)
    p = np.asarray(c.camera.position)[None, None] + ray * (a["depth"] / (ray @ forward))[..., None]
    n = np.cross(p[1:-1, 2:] - p[1:-1, :-2], p[2:, 1:-1] - p[:-2, 1:-1])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    n *= np.sign(n[..., 1:2])  # (a height field: its geometric normal points up)
    got = a["normal"][1:-1, 1:-1]
    ok = (a["mask"][1:-1, 1:-1, 0] > 0.99) & np.isfinite(n).all(axis=2)
    agree = np.sum(n[ok] * got[ok], axis=1)
    assert np.median(agree) > math.cos(math.radians(6)), np.median(agree)
    assert np.all(got[ok][:, 1] > 0), "the sea's geometric normal points up everywhere (a height field)"


def test_the_mask_tells_sea_sky_objects_and_background_clouds_apart(ctx):
    c = cfg(base=load_preset("default"))
    beauty, a, _ = passes(ctx, c)
    mask, depth = a["mask"], a["depth"]
    assert np.allclose(mask.sum(axis=2), 1.0, atol=1e-3)
    top, bottom = mask[:5], mask[-5:]
    assert np.all(top[..., 3] + top[..., 1] > 0.99)  # sky (and background clouds) above
    assert np.all(bottom[..., 0] > 0.99)  # the sea below
    assert 0.01 < (mask[..., 2] > 0.99).mean() < 0.5  # the platform and pillars
    assert (mask[..., 1] > 0.5).any()  # background clouds
    sky = mask[..., 3] > 0.99
    assert np.all(np.isinf(depth[sky])) and np.all(np.isfinite(depth[mask[..., 0] > 0.99]))
    objects = mask[..., 2] > 0.99
    assert np.all(depth[objects] < 1000)
    # (the objects pass is where the objects are: the same frame without them has none)
    _, none, _ = passes(ctx, cfg(), ("mask",))
    assert (none["mask"][..., 2] == 0).all()


@pytest.mark.parametrize("edge_px", [36, 4, 2])
def test_no_back_face_shows_from_25_m_straight_down(ctx, edge_px):
    """At most 1 % of the sea's pixels see the surface from behind (its geometric normal facing
    away from the camera), at any tessellation density."""
    c = cfg(*down(25), f"clouds.edge_px={edge_px}", w=640, h=360)
    _, a, _ = passes(ctx, c, ("normal", "mask"))
    ray, _ = rays(c)
    sea = a["mask"][..., 0] > 0.99
    behind = np.sum(a["normal"] * ray, axis=2) > 0
    assert (behind & sea).sum() <= 0.01 * sea.sum(), (behind & sea).mean()


def test_from_below_the_sea_is_seen_from_behind(ctx):
    """The same measure from under the layer: the underside is what shows (so the test above
    can fail)."""
    c = cfg("camera.position=0,-15,0", "camera.look_at=none", "camera.yaw=10", "camera.pitch=20")
    _, a, _ = passes(ctx, c, ("normal", "mask"))
    ray, _ = rays(c)
    sea = a["mask"][..., 0] > 0.99
    behind = np.sum(a["normal"] * ray, axis=2) > 0
    assert sea.mean() > 0.3 and (behind & sea).sum() > 0.95 * sea.sum()


def test_the_python_api_returns_the_passes():
    import vkclouds

    # (the seed's carpet: the sea within its relief of the plane, 100 m below)
    out = vkclouds.render(
        width=64, height=36, msaa=1, aovs=("depth", "mask"), camera=(0, 100, 0), yaw=0, pitch=-89.9, overrides={"clouds.formations": 0}
    )
    assert set(out) == {"beauty", "depth", "mask"}
    assert out["beauty"].shape == (36, 64, 4) and out["beauty"].dtype == np.uint8
    assert out["depth"].shape == (36, 64) and out["depth"].dtype == np.float32
    assert out["mask"].shape == (36, 64, 4)
    assert np.all(np.abs(out["depth"] - 100) < 20)
    with pytest.raises(vkclouds.errors.ConfigError, match="unknown AOV 'z'"):
        vkclouds.render(width=16, height=9, msaa=1, aovs=("z",))
