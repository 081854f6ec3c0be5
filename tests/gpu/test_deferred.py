"""The deferred path (render.shading = deferred: vkclouds/renderer/clouds.py, DEFERRED_STEPS):
the geometry pass writes the sea's surface buffer, the light pass lights each pixel once from
it. It draws the forward path's picture, from every kind of camera, with and without MSAA."""

import numpy as np
import pytest

from vkclouds.config import Config, apply_overrides
from vkclouds.renderer.scene import Scene

CAMERAS = {
    "default": [],
    "straight down from 600 m": ["camera.position=0,600,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89.9"],
    "straight down from 25 m": ["camera.position=0,25,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89.9"],
    "grazing from 30 m": ["camera.position=0,30,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-3"],
    "level inside the layer": ["camera.position=0,3,0", "camera.look_at=none", "camera.yaw=20", "camera.pitch=0"],
    "below the layer": ["camera.position=0,-40,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=25"],
    "an island": ["--preset", "islands"],
}


def _pair(ctx, sets, msaa):
    preset = sets[1] if sets[:1] == ["--preset"] else None
    base = Config()
    if preset:
        from vkclouds.api import load_preset

        base = load_preset(preset)
        sets = []
    c = apply_overrides(base, ["render.width=160", "render.height=96", f"render.msaa={msaa}", *sets]).validate()
    s = Scene.open(ctx, c)
    try:
        out = {}
        for shading in ("forward", "deferred"):
            run = apply_overrides(c, [f"render.shading={shading}"]).validate()
            assert s.prepare(run).path == shading
            out[shading] = s.render(run)[..., :3].astype(np.float64)
        return out["forward"], out["deferred"]
    finally:
        s.close()


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_the_deferred_path_draws_the_forward_picture(ctx, camera):
    """One sample a pixel: each pixel is the point one fragment covered, lit by the same
    function (glsl/include/sea_pixel.glsl), from what the surface buffer kept of it; the
    background clouds are blended over the lit sea as the forward path blends them."""
    forward, deferred = _pair(ctx, CAMERAS[camera], 1)
    diff = np.abs(forward - deferred)
    assert forward.std() > 2.0, "a picture with something in it"
    assert diff.mean() <= 1.0 and np.percentile(diff, 99.9) <= 2.0 and diff.max() <= 8.0, (diff.mean(), np.percentile(diff, 99.9), diff.max())


@pytest.mark.parametrize("camera", ["default", "straight down from 600 m", "grazing from 30 m", "an island"])
def test_the_deferred_path_with_msaa_keeps_the_edges(ctx, camera):
    """Four samples: the light pass writes only the sea's samples (the objects' and the sky's
    keep theirs) and lights each surface a pixel's samples hold (a silhouette's two) once,
    clamped as each sample's store clamps it before the resolve. (A few pixels in ten thousand,
    on silhouettes, differ by more: there the forward path lights a triangle's values
    extrapolated to the pixel's centre, and the deferred path the values of a neighbour within
    a fifth of a pixel.)"""
    forward, deferred = _pair(ctx, CAMERAS[camera], 4)
    diff = np.abs(forward - deferred)
    assert diff.mean() <= 1.0 and np.percentile(diff, 99.9) <= 6.0, (diff.mean(), np.percentile(diff, 99.9), diff.max())
    assert (diff.max(axis=2) > 8).mean() <= 1e-3


def _linear(img):
    from vkclouds.colour import srgb_to_linear

    return srgb_to_linear(img / 255.0)


@pytest.mark.parametrize("camera", ["default", "grazing from 30 m", "an island"])
def test_the_deferred_edges_are_no_worse_against_a_supersampled_reference(ctx, camera):
    """At the edges (sea against sky, objects and itself: where the picture's depth jumps), the
    deferred path's MSAA pixels are as near a 16-sample reference (one sample a pixel at four
    times the width and height, averaged in linear light) as the forward path's."""
    sets = CAMERAS[camera]
    forward, deferred = _pair(ctx, sets, 4)
    preset = sets[1] if sets[:1] == ["--preset"] else None
    from vkclouds.api import load_preset

    base = load_preset(preset) if preset else Config()
    big = apply_overrides(base, ["render.width=640", "render.height=384", "render.msaa=1", *([] if preset else sets)]).validate()
    s = Scene.open(ctx, big)
    try:
        ref_img = s.render(big)[..., :3].astype(np.float64)
        depth = s.render_aovs(big, ("depth",))["depth"]
    finally:
        s.close()
    ref = _linear(ref_img).reshape(96, 4, 160, 4, 3).mean(axis=(1, 3))
    far = np.where(np.isfinite(depth), depth, 1e6).reshape(96, 4, 160, 4)
    lo, hi = far.min(axis=(1, 3)), far.max(axis=(1, 3))
    edges = hi > 1.5 * lo  # a pixel whose 16 samples see surfaces at depths half again apart
    assert edges.sum() >= 20, "a view with edges"
    from vkclouds.colour import linear_to_srgb

    ref = linear_to_srgb(ref) * 255.0  # (8-bit levels, as the pictures are compared)
    err_f = np.abs(forward - ref).max(axis=2)[edges]
    err_d = np.abs(deferred - ref).max(axis=2)[edges]
    worse = err_d - err_f
    assert err_d.mean() <= err_f.mean() + 0.25, (err_d.mean(), err_f.mean())
    assert np.percentile(worse, 99) <= 1.0, (np.percentile(worse, 99), worse.max(), edges.sum())


def test_a_skybox_face_is_the_same_on_either_path(ctx):
    """A cube map's faces: a camera whose axes are mirrored (the sea's top is a front face
    there) and a square view straight up, down and to the sides, from below the layer too."""
    from vkclouds.scene.camera import Camera, face_cameras

    for height in (12.0, -30.0):
        c = apply_overrides(Config(), ["render.width=96", "render.height=96", "render.msaa=4", f"camera.position=0,{height},0"]).validate()
        s = Scene.open(ctx, c)
        try:
            eye = Camera.from_config(c.camera)
            pictures = {}
            for shading in ("forward", "deferred"):
                run = apply_overrides(c, [f"render.shading={shading}"]).validate()
                pictures[shading] = {
                    name: s.render_view(run, cam)[..., :3].astype(np.float64) for name, cam in face_cameras(eye.position, eye.near, eye.far)
                }
            for name in pictures["forward"]:
                diff = np.abs(pictures["forward"][name] - pictures["deferred"][name])
                assert diff.mean() <= 1.0 and np.percentile(diff, 99.9) <= 8.0, (height, name, diff.mean(), diff.max())
            assert np.std(pictures["forward"]["ny"]) > 1.0  # (the sea is in the face looking down or up)
        finally:
            s.close()
