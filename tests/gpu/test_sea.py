"""The endless cloud sea (vkclouds/scene/plane.py, glsl/include/sea.glsl): rings to the horizon
from any height, without cracks at level boundaries, popping when a level re-snaps, or shimmer
far away; rendered on the test device with strict validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vkclouds.config import Config, WorldObject, apply_overrides
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera

W, H = 640, 360


SIZE = [f"render.width={W}", f"render.height={H}", "render.msaa=1"]


# red clouds, no fog, no rim fade, no background: a cloud pixel is red, anything else is sky
MASK = [
    "light.albedo=1,0,0",
    "fog.start=20000",
    "fog.end=30000",
    "clouds.fade_start=1",
    "clouds.fade_end=1",
    "light.sun_azimuth=180",
    "background.enabled=false",
]


def cfg(*sets):
    return apply_overrides(Config(), [*SIZE, *sets]).validate()


def view(x, y, z, yaw, pitch):
    return [f"camera.position={x},{y},{z}", "camera.look_at=none", f"camera.yaw={yaw}", f"camera.pitch={pitch}"]


@pytest.fixture(scope="module", params=[2, 4], ids=["2m-rings", "4m-rings"])
def scene(ctx, request):
    """The default sea (4 m rings), and the one of clouds.ring_cell = 2 (a test's configs add ``scene.sets``)."""
    sets = [f"clouds.ring_cell={request.param}"]
    s = Scene.open(ctx, cfg(*sets))
    s.sets = sets
    yield s
    s.close()


def grey(img):
    return img[..., :3].astype(float) @ [0.2126, 0.7152, 0.0722] / 255.0


def textured_blocks(img, rows=slice(None)):
    """Share of the 16 x 16 blocks (of ``rows``) whose grey level varies by more than 2/255."""
    g = grey(img)[rows]
    h, w = g.shape[0] // 16 * 16, g.shape[1] // 16 * 16
    blocks = g[:h, :w].reshape(h // 16, 16, w // 16, 16).std(axis=(1, 3))
    return (blocks > 2 / 255).mean()


# ---------------------------------------------------------------- GPU: coverage from any height
@pytest.fixture(scope="module")
def hd(ctx):
    """The capture's default size (the band limit depends on the pixel footprint)."""
    s = Scene.open(ctx, cfg("render.width=1280", "render.height=720"))
    yield s
    s.close()


def test_from_80_m_looking_down_the_frame_is_cloud_to_its_top(hd):
    img = hd.render(cfg("render.width=1280", "render.height=720", *view(0, 80, 0, 0, -35)))
    assert textured_blocks(img) >= 0.9


def test_from_300_m_the_lower_half_is_cloud(hd):
    img = hd.render(cfg("render.width=1280", "render.height=720", *view(0, 300, 0, 0, -20)))
    assert textured_blocks(img, slice(360, 720)) >= 0.9


@pytest.mark.parametrize("height", [30, 100, 300])
def test_no_cracks_looking_straight_down(scene, height):
    img = scene.render(cfg(*scene.sets, *MASK, *view(0.37, height, -0.61, 13, -89.9)))
    holes = ~(img[..., 0].astype(int) > img[..., 2].astype(int) + 25)
    assert holes.sum() == 0, f"{holes.sum()} sky pixels inside the sea from {height} m"
    assert scene.last_frame.rings  # rings in view, not only the 1 m plane


@pytest.mark.parametrize("cam", [view(0, -50, 0, 0, 10), view(0, -50, 0, 40, 0), view(0, -50, 0, 0, -30)], ids=["up", "level", "down"])
def test_from_below_the_layer_the_underside_is_a_ceiling(scene, cam):
    """From 50 m below, the sea is a cloud ceiling above the horizon, darker than from above
    (lit from beneath), and looking down there is nothing but haze."""
    img = scene.render(cfg(*scene.sets, *cam)).astype(float)
    g = grey(img)
    cam_ = Camera.from_config(cfg(*cam).camera)
    horizon = cam_.project(cam_.position + forward_far(cam_), W, H)[1]
    if cam[-1].endswith("=-30"):
        assert g.std() < 0.02  # haze below, no sea
        return
    top = g[: max(int(horizon) - 20, 16)]
    assert textured_blocks(img, slice(0, max(int(horizon) - 20, 16))) >= 0.9
    above = scene.render(cfg(*scene.sets, *view(0, 80, 0, 0, -35)))
    assert top.mean() < grey(above).mean()


def forward_far(cam):
    """From the camera to a point at the plane's height far ahead (the horizon's row)."""
    f = cam.forward
    d = np.array([f[0], 0.0, f[2]]) / np.hypot(f[0], f[2])
    p = np.asarray(cam.position, np.float64) + d * 1.0e5
    p[1] = 0.0
    return p - np.asarray(cam.position, np.float64)


# ---------------------------------------------------------------- GPU: no popping, no shimmer
@pytest.mark.parametrize("boundary", [2.0, 4.0, 8.0, 16.0, 32.0, 64.0])
def test_no_popping_when_a_level_resnaps(scene, boundary):
    """Crossing ``boundary`` (where the levels snapped to it and all inside them re-snap: with
    2 m rings level log2(boundary) - 1, with 4 m ones log2(boundary) - 2) changes the picture no
    more than any other equal move nearby."""

    def at(x):
        return scene.render(cfg(*scene.sets, *view(x, 13, 0, 90, -14))).astype(float)

    xs = [boundary + d for d in (-0.05, -0.03, -0.01, 0.01, 0.03, 0.05)]
    frames = [at(x) for x in xs]
    steps = [np.abs(a - b).mean() for a, b in zip(frames, frames[1:], strict=False)]
    across, others = steps[2], steps[:2] + steps[3:]
    assert across <= 1.5 * max(others) + 0.05, steps


def test_the_far_sea_does_not_shimmer(scene):
    """Between t and t + 1/60 s the far third of the visible sea moves no more than the near
    third: its change per unit of its own contrast (|dI/dt| over |grad I|, the apparent motion
    in pixels) is no larger. The far sea is finer in pixels, so it changes more pixels as it
    evolves; what shimmer adds is change its detail does not explain (a pattern that jumps
    between frames), which the band limit must fade out."""
    c = cfg(*scene.sets, "background.enabled=false", "render.time=20")
    a = scene.render(c).astype(float)
    b = scene.render(dataclasses.replace(c, render=dataclasses.replace(c.render, time=20 + 1 / 60))).astype(float)
    cam = Camera.from_config(c.camera)
    horizon = int(np.ceil(cam.project(cam.position + forward_far(cam), W, H)[1])) + 2
    rows = np.arange(horizon, H)
    third = len(rows) // 3
    change = np.abs(a - b)[..., :3].mean(axis=2)
    gy, gx = np.gradient(a[..., :3].mean(axis=2))
    contrast = np.hypot(gx, gy)

    def motion(r):
        return change[r].mean() / contrast[r].mean()

    far, near = motion(rows[:third]), motion(rows[-third:])
    assert change[rows[-third:]].mean() > 0  # it does move
    assert far <= near, (far, near)


# ---------------------------------------------------------------- GPU: objects meet the clouds
def test_a_pillar_250_m_away_stands_in_visible_cloud(ctx):
    """In every column of a pillar 250 m away, the lowest pillar pixel has cloud (not fog)
    within 2 px below it."""
    base = cfg(*view(0, 13, 0, 0, -3))
    pillar = WorldObject(kind="cylinder", position=(0.0, -20.0, -250.0), size=(16.0, 50.0, 16.0), color=(0.8, 0.4, 0.2))
    with_pillar = dataclasses.replace(base, objects=(pillar,))
    imgs = []
    for c in (base, with_pillar):
        s = Scene.open(ctx, c)
        try:
            imgs.append(s.render(c).astype(int))
        finally:
            s.close()
    plain, pil = imgs
    obj = np.abs(pil - plain)[..., :3].max(axis=2) > 12
    cols = np.nonzero(obj.sum(axis=0) >= 3)[0]
    assert len(cols) >= 5
    fog = np.array(base.fog.color) * 255  # the sRGB fog colour
    bad = []
    for x in cols:
        lowest = np.nonzero(obj[:, x])[0].max()
        below = plain[lowest + 1 : lowest + 3, x, :3]
        if not (np.abs(below - fog).max(axis=1) > 6).any():
            bad.append(x)
    assert not bad, f"fog, not cloud, under the pillar in columns {bad}"


@pytest.mark.parametrize(
    "cam", [None, view(0, 80, 0, 0, -35), view(0, -50, 0, 40, 10), view(0, 3, 0, 30, 0)], ids=["default", "high", "below", "inside"]
)
def test_culling_the_hidden_faces_keeps_the_picture(ctx, cam):
    """With the faces culled that no ray from the camera meets first, the picture is the
    unculled one but for single pixels where the displacement along the normal folds the
    surface over (they showed the fold's underside)."""
    from vkclouds.presets import load_preset

    c = apply_overrides(load_preset(None), [*SIZE, *(cam or [])]).validate()
    s = Scene.open(ctx, c)
    try:
        culled = s.render(c).astype(int)
        faces = s.last_frame.faces
        s.renderer.face_culling = False
        plain = s.render(c).astype(int)
        assert s.last_frame.faces is None
    finally:
        s.close()
    y = c.camera.position[1]
    assert (faces is None) == (abs(y) <= 9.7 and cam is not None and y == 3)
    differ = np.abs(culled - plain)[..., :3].max(axis=2) > 8
    assert differ.mean() <= 5e-4, f"{differ.sum()} pixels differ"


def test_the_noise_planes_are_the_volume_at_the_sea(ctx):
    """glsl/sea_slice.comp's planes: array layer k is the trilinear sample of the sea's noise at
    the plane height and the frame's time for noise layer k (so a bilinear sample of it is the
    volume's there), layer 4 the coverage field's fixed plane; the height planes hold their
    first channel."""
    from vkclouds.scene.contracts import SEA_SLICES
    from vkclouds.worley.volume import sea_texels

    c = cfg("render.time=7.3", "clouds.height=2.5")
    s = Scene.open(ctx, c)
    try:
        s.render(c)
        got = s.renderer.slices.slices[0].readback().astype(np.float64)
        heights = s.renderer.slices.heights[0].readback().astype(np.float64)
        tex = sea_texels(s.volume).astype(np.float64)  # [z, y, x, 4]
    finally:
        s.close()
    n = tex.shape[1]
    assert got.shape == (SEA_SLICES.value, n, n, 4) and heights.shape == (SEA_SLICES.value, n, n, 1)

    def plane(along):
        v = along * n - 0.5
        y0 = int(np.floor(v)) % n
        t = v - np.floor(v)
        return (1 - t) * tex[:, y0] + t * tex[:, (y0 + 1) % n]  # [z, x, 4]

    for k, layer in enumerate(c.clouds.layers):
        want = plane(c.clouds.height * 0.01 * c.clouds.tiling[1] * layer.tiling + c.render.time * c.clouds.scroll[1])
        assert np.abs(got[k] - want).max() < 2e-3, k  # half-float storage
        assert np.abs(heights[k, ..., 0] - want[..., 0]).max() < 2e-3, k
    assert np.abs(got[4] - plane(0.37)).max() < 2e-3  # the coverage field (COVERAGE_PLANE)
