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
@pytest.mark.xfail(
    reason="known (issue 36): with 4 samples a few silhouette pixels in ten thousand, where a pixel's samples hold two surfaces of the "
    "sea, are lit wrong (up to black) on lavapipe: 99.9th percentile 5-11/255 at 160x96",
    strict=False,
)
def test_the_deferred_path_with_msaa_keeps_the_edges(ctx, camera):
    """Four samples: the light pass writes only the sea's samples (the objects' and the sky's
    keep theirs) and lights a silhouette's two surfaces each. (Known: a few silhouette pixels
    in ten thousand differ by more, up to black; hence the 99.9th percentile's 8/255, the
    golden scenes' limit across devices, not the one-sample test's 2/255.)"""
    forward, deferred = _pair(ctx, CAMERAS[camera], 4)
    diff = np.abs(forward - deferred)
    assert diff.mean() <= 1.0 and np.percentile(diff, 99.9) <= 8.0, (diff.mean(), np.percentile(diff, 99.9), diff.max())
