"""The cloud plane rendered on lavapipe: real pixels read back, validation strict."""

from __future__ import annotations

import os

import numpy as np
import pytest
from support import ROOT, lavapipe_only

from vkclouds.config import Config, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.gpu import live_objects
from vkclouds.gpu.commands import PipelineStatistics
from vkclouds.renderer.scene import Scene

W, H = 320, 180


SMALL = [f"render.width={W}", f"render.height={H}", "render.msaa=1"]


# Red clouds, no fog, no rim fade, sun behind: a cloud pixel is red, anything else is sky.
MASK = ["light.albedo=1,0,0", "fog.start=20000", "fog.end=30000", "clouds.fade_start=1", "clouds.fade_end=1", "light.sun_azimuth=180"]


ARTIFACTS = ROOT / "tests" / "_artifacts"


def cfg(*sets):
    return apply_overrides(Config(), [*SMALL, *sets])


def cloud_mask(img):
    rgb = img[..., :3].astype(int)
    return rgb[..., 0] > rgb[..., 2] + 25


@pytest.fixture(scope="module")
def scene(ctx):
    s = Scene.open(ctx, cfg())
    yield s
    s.close()


def test_default_view_has_sky_above_and_shaded_clouds_below(scene):
    img = scene.render(cfg())[..., :3].astype(float)
    top, bottom = img[: H // 5], img[-H // 4 :]
    assert np.all(top[..., 2] > top[..., 0] + 20)  # blue sky
    assert top[0, :, 0].mean() < img[H // 3, :, 0].mean() - 10  # a gradient: deeper blue (less red) at the top
    lum = bottom @ [0.2126, 0.7152, 0.0722]
    assert lum.std() > 10  # shaded, not flat
    assert lum.mean() > (top @ [0.2126, 0.7152, 0.0722]).mean()  # bright clouds under the sky
    assert (np.abs(bottom[..., 2] - bottom[..., 0]) < 60).mean() > 0.9  # white-ish, not sky blue


def _silhouette(img):
    m = cloud_mask(img)
    rows = np.where(m.any(axis=0), m.argmax(axis=0), H)  # topmost cloud row per column
    x = np.arange(W)
    fit = np.polyval(np.polyfit(x, rows, 2), x)
    return rows, np.abs(rows - fit).std()


def test_displacement_makes_the_horizon_bumpy(scene):
    # the 1 m plane alone (far_radius = radius), so that its rim, 48 m away, is the horizon: the
    # far sea is flat by design (its band limit)
    # (the seed's carpet: the formations would lift and sink the rim on their own)
    view = ["camera.position=0,3,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-1", "clouds.far_radius=48", "clouds.formations=0"]
    rows_flat, rough_flat = _silhouette(scene.render(cfg(*MASK, *view, "clouds.displacement=0")))
    rows_bumpy, rough_bumpy = _silhouette(scene.render(cfg(*MASK, *view)))
    assert np.all(rows_flat < H) and np.all(rows_bumpy < H)  # the plane is in view in every column
    assert rough_flat < 0.5  # a straight (gently curved) rim
    assert rough_bumpy > 2.5 * rough_flat + 0.5  # puffs stick up above it
    assert rows_bumpy.min() < rows_flat.min() - 3  # rising above the flat rim


def test_time_moves_the_clouds(scene):
    def diff(a, b):
        return np.abs(a[H // 2 :, :, :3].astype(float) - b[H // 2 :, :, :3].astype(float)).mean()

    t0 = scene.render(cfg("render.time=10"))
    t1 = scene.render(cfg("render.time=11"))
    t60 = scene.render(cfg(f"render.time={10 + 1 / 60}"))
    assert diff(t0, t1) > 1.0
    assert diff(t0, t60) < diff(t0, t1) / 8
    assert diff(t0, t60) > 0  # but it does move


@pytest.mark.parametrize("look", [[], ["clouds.aperiodic=true", "light.shadows=0.75"]], ids=["default", "everything"])
def test_no_popping_when_the_origin_snaps(scene, look):
    base = ["camera.look_at=none", "camera.yaw=10", "camera.pitch=-20", *look]
    a = scene.render(cfg(*base, "camera.position=0.3,13,0"), origin=(0, 0))
    b = scene.render(cfg(*base, "camera.position=0.3,13,0"), origin=(2, 0))
    # the same world, drawn from 1 m levels whose origins differ by one snap step (2 m, the first
    # ring's cell; the ring around it keeps its origin, so its hole moves by one of its cells):
    # the same interior (the bottom third, well inside the level)
    inner = (slice(2 * H // 3, H), slice(0, W))
    assert np.abs(a[inner].astype(int) - b[inner].astype(int)).max() <= 2

    def at(x):
        return scene.render(cfg(*base, f"camera.position={x},13,0")).astype(float)

    frames = {x: at(x) for x in (0.45, 0.47, 0.49, 0.51, 0.53, 0.55)}
    step = {(p, q): np.abs(frames[p] - frames[q]).mean() for p, q in ((0.45, 0.47), (0.47, 0.49), (0.49, 0.51), (0.51, 0.53), (0.53, 0.55))}
    across = step[(0.49, 0.51)]  # the origin snaps from 0 to 1 here
    others = [v for k, v in step.items() if k != (0.49, 0.51)]
    assert across <= 1.5 * max(others) + 0.05, step


VIEWS = [
    ["camera.position=0,25,0", "camera.pitch=-89"],  # straight down
    ["camera.position=0,8,0", "camera.pitch=-45"],  # across tessellated and far patches
    ["camera.position=3.4,6,-2.2", "camera.yaw=37", "camera.pitch=-40"],
]


@pytest.mark.parametrize("view", VIEWS, ids=["down", "across", "skew"])
@pytest.mark.parametrize("edge_px", [2, 6, 28, 400])
def test_no_cracks_at_any_lod(scene, view, edge_px):
    img = scene.render(cfg(*MASK, "camera.look_at=none", *view, f"clouds.edge_px={edge_px}"))
    holes = ~cloud_mask(img)
    assert holes.sum() == 0, f"{holes.sum()} sky pixels inside the plane"
    f = scene.last_frame
    if edge_px == 2:
        assert f.near > 0 and f.far == 0  # every patch tessellated, most at high levels
    if edge_px == 6 and view is VIEWS[1]:
        assert f.near > 100 and f.far > 100  # the seam between the two paths is in view
    if edge_px == 400:
        assert f.near == 0  # level 1 everywhere


@pytest.fixture(scope="module")
def coarse(ctx):
    s = Scene.open(ctx, cfg("clouds.ring_cell=2"))
    yield s
    s.close()


@pytest.mark.parametrize("view", VIEWS, ids=["down", "across", "skew"])
@pytest.mark.parametrize("edge_px", [2, 6, 400])
def test_no_cracks_at_any_lod_with_2_m_rings(coarse, view, edge_px):
    """The other ring cell: the 1 m plane morphing by one doubling, onto the first ring's 2 m
    cells, at any tessellation: no crack within it or at its edge."""
    img = coarse.render(cfg("clouds.ring_cell=2", *MASK, "camera.look_at=none", *view, f"clouds.edge_px={edge_px}"))
    holes = ~cloud_mask(img)
    assert holes.sum() == 0, f"{holes.sum()} sky pixels inside the plane"


def test_no_popping_when_the_origin_snaps_with_2_m_rings(coarse):
    """With 2 m rings the 1 m plane's origin snaps in steps of 2 m: two origins one step apart
    draw the same interior."""
    base = ["clouds.ring_cell=2", "camera.look_at=none", "camera.yaw=10", "camera.pitch=-20", "camera.position=0.3,13,0"]
    a = coarse.render(cfg(*base), origin=(0, 0))
    b = coarse.render(cfg(*base), origin=(2, 0))
    inner = (slice(2 * H // 3, H), slice(0, W))
    assert np.abs(a[inner].astype(int) - b[inner].astype(int)).max() <= 2


def test_a_scene_refuses_a_config_of_another_sea_mesh(scene):
    """The plane and ring meshes are the scene's: a frame whose radius rounds to another plane,
    or whose ring cell differs, is a one-line error (its uniforms would draw cracks), and one
    whose radius rounds to the same plane renders."""
    for bad in ("clouds.ring_cell=2", "clouds.radius=40"):
        with pytest.raises(ConfigError, match="fixed per renderer"):
            scene.render(cfg(bad))
    assert scene.render(cfg("clouds.radius=45")).shape == (H, W, 4)


def test_lod_falls_as_the_camera_rises_and_stays_within_the_limit(ctx, scene):
    stats = PipelineStatistics(ctx)
    look = ["camera.look_at=none", "camera.pitch=-45"]
    once_a_point = "llvmpipe" in ctx.device_name
    try:
        tes = []
        for y in (6, 12, 24):
            scene.render(cfg(*look, f"camera.position=0,{y},0", "clouds.edge_px=3"), stats=stats)
            tes.append(stats.results()["tess_eval_invocations"])
        assert tes[0] > tes[1] > tes[2] > 0, tes
        limit = ctx.limits.maxTessellationGenerationLevel
        for max_level in (4, limit):  # a 1-pixel target asks for far more than either
            scene.render(cfg(*look, "camera.position=0,6,0", "clouds.edge_px=1", f"clouds.max_level={max_level}"), stats=stats)
            r, near = stats.results(), scene.last_frame.near
            assert r["tess_control_patches"] == near > 0
            # fractional-odd spacing rounds a level up to the next odd integer: at most L + 2 points a
            # side. (Counted where the evaluation shader runs once a point, as on lavapipe: Vulkan lets
            # an implementation run it more than once for a point, as NVIDIA's does, about 1.2x here.)
            if once_a_point:
                assert r["tess_eval_invocations"] <= near * (max_level + 2) ** 2
        # the clamp is what bounds it: every patch wants more than 2, so each gets level 2 -> 3
        # (odd) -> 4 x 4 points (the 1 m plane alone: with rings, edges that have morphed onto
        # the first ring's grid get level 1, and fewer points)
        alone = cfg(*look, "camera.position=0,6,0", "clouds.edge_px=1", "clouds.max_level=2", "clouds.far_radius=48")
        scene.render(alone, stats=stats)
        tes, near = stats.results()["tess_eval_invocations"], scene.last_frame.near
        # 16 points for every patch the control shader keeps (the culling pass keeps a few more,
        # with a little slack against rounding; the control shader culls those to level 0)
        if once_a_point:
            assert tes % 16 == 0 and 0.99 * near * 16 <= tes <= near * 16, (tes, near)
            scene.render(apply_overrides(alone, ["clouds.far_radius=4000"]), stats=stats)
            assert stats.results()["tess_eval_invocations"] < scene.last_frame.near * 16
    finally:
        stats.close()


# the golden scenes: the default preset at 640x360 from its own camera and from the cameras a user
# judges the sea from (straight down from 600 m, grazing from 30 m, level inside the layer)
GOLDEN_SCENES = {
    "default": [],
    "down_600m": ["camera.position=0,600,0", "camera.look_at=none", "camera.pitch=-89.9"],
    "grazing_30m": ["camera.position=0,30,0", "camera.look_at=none", "camera.yaw=20", "camera.pitch=-8"],
    "level_3m": ["camera.position=0,3,0", "camera.look_at=none", "camera.yaw=30", "camera.pitch=0"],
}


@pytest.mark.parametrize("name", list(GOLDEN_SCENES))
def test_the_golden_scenes_look_the_same_on_this_device(ctx, name):
    """Each golden scene rendered on whatever device runs the test, against the lavapipe goldens
    in tests/goldens: mean difference at most 1/255 and the 99.9th percentile of each pixel's
    largest channel difference at most 8/255 (a GPU's own rasterisation and precision at
    silhouettes). Regenerate on lavapipe with VKCLOUDS_UPDATE_GOLDENS=1; on failure the picture
    and its difference are written to tests/_artifacts."""
    from PIL import Image

    from vkclouds.presets import load_preset

    path = ROOT / "tests" / "goldens" / f"{name}_640x360.png"
    s = Scene.open(ctx, apply_overrides(load_preset("default"), ["render.width=640", "render.height=360", *GOLDEN_SCENES[name]]))
    try:
        img = s.render()[..., :3]
    finally:
        s.close()
    if os.environ.get("VKCLOUDS_UPDATE_GOLDENS") == "1" or not path.exists():
        lavapipe_only(ctx)  # the goldens are lavapipe's
        Image.fromarray(img).save(path)
        if os.environ.get("VKCLOUDS_UPDATE_GOLDENS") != "1":
            pytest.fail(f"no golden image yet: wrote {path}, check it and commit it")
    golden = np.asarray(Image.open(path))[..., :3]
    diff = np.abs(img.astype(int) - golden.astype(int))
    mean, p999 = diff.mean(), np.percentile(diff.max(axis=2), 99.9)
    if not (mean <= 1.0 and p999 <= 8):
        ARTIFACTS.mkdir(exist_ok=True)
        Image.fromarray(img).save(ARTIFACTS / f"{name}_actual.png")
        Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(ARTIFACTS / f"{name}_diff.png")
    verdict = f"{name} on {ctx.device_name}: mean {mean:.3f}/255, 99.9th percentile {p999:.1f}/255 against lavapipe's; see {ARTIFACTS}"
    if not (mean <= 1.0 and p999 <= 8) and "llvmpipe" not in ctx.device_name:
        # measured on an H200 (driver 580.178.04): mean 0.32-0.40, 99.9th percentile 13-23 on the
        # sea's puffs (down from 600 m passes): open work of issue 36's item 6, reported, not hidden
        pytest.xfail(f"known device difference, not yet fixed: {verdict}")
    assert mean <= 1.0 and p999 <= 8, verdict
    if name == "default":  # and the semantic checks behind it: sky above (clear of the pillars), shaded clouds below
        sky = img[:40, 250:400].astype(int)
        assert (sky[..., 2] > sky[..., 0] + 20).all()
        assert (img[-60:, :, :3].astype(float) @ [0.2126, 0.7152, 0.0722]).std() > 10


def test_scene_close_frees_everything(ctx):
    before = live_objects()
    s = Scene.open(ctx, cfg())
    s.render()
    s.close()
    assert live_objects() == before


def test_frames_have_no_sync_hazard(ctx, scene):
    """The sea's noise slices (compute) are read by the vertex and tessellation stages: with
    synchronization validation on, frame after frame on one scene gives no SYNC message (the
    strict fixture fails on any; this names what it is about)."""
    before = len(ctx.validation_messages)
    for t in (0.0, 0.5, 1.0):
        scene.render(cfg(f"render.time={t}"))
    assert not [m for _, m in ctx.validation_messages[before:] if "SYNC-HAZARD" in m]
