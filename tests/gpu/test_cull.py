"""GPU-driven frames (glsl/cull.comp, vkclouds/renderer/clouds.py): the culling pass keeps every
patch and ring block the numpy reference keeps (vkclouds/scene/plane.py), picks the same
tessellated or far path, keeps its draws under the tessellator's vertex limit, and a frame
drawn with culling off looks the same; the fallback draw paths render the same picture; a
frame's commands are recorded once and resubmitted until something they depend on changes."""

from __future__ import annotations

import numpy as np
import pytest
from support.oracles import edge_levels, fogged_test, ring_draws, ring_variant, tess_vertex_bound, visible_patches

from vkclouds.config import Config, apply_overrides
from vkclouds.renderer.clouds import TESS_VERTICES_PER_DRAW
from vkclouds.renderer.scene import Scene
from vkclouds.scene.contracts import FAR_MARGIN
from vkclouds.scene.layouts import displacement_bound

W, H = 480, 270


# the seed's carpet: its boxes are a few metres deep, so that a view that keeps every patch is
# the culling's fault (the formations' valleys deepen them: the "formations" camera)
SIZE = [f"render.width={W}", f"render.height={H}", "render.msaa=1", "clouds.formations=0"]


def cfg(*sets):
    return apply_overrides(Config(), [*SIZE, *sets]).validate()


def view(x, y, z, yaw, pitch):
    return [f"camera.position={x},{y},{z}", "camera.look_at=none", f"camera.yaw={yaw}", f"camera.pitch={pitch}"]


CAMERAS = {
    "default": [],
    "rim": view(0, 12, 0, 60, -4),  # towards the rim fade, grazing
    "high": view(0, 80, 0, 0, -35),
    "level": view(0, 3, 0, 30, 0),
    "down": view(0.37, 30, -0.61, 13, -89.9),
    "below": view(0, -50, 0, 40, 5),
    "moved": view(1234.5, 20, -987.25, 200, -15),
    # no background clouds and thick fog: the fog culls the far rings
    "foggy": ["background.enabled=false", "fog.end=400", *view(0, 40, 0, 10, -10)],
    # the default formations (valleys 40 m deep) from a little higher
    "formations": ["clouds.formations=40", *view(0, 60, 0, 30, -20)],
}


@pytest.fixture(scope="module")
def scene(ctx):
    s = Scene.open(ctx, cfg())
    yield s
    s.close()


def reference(scene, c):
    """What the CPU reference keeps for the last frame: visible patches (nearest first), which
    of them are far, and the ring draws as a set of (level, first index) of each cell kept."""
    r, frame = scene.renderer, scene.last_frame
    u, eye = frame.uniforms, frame.camera.position
    planes = u["frustum"].astype(np.float64)
    bound = displacement_bound(c.clouds, r.spread)
    rise = bound - c.clouds.formations  # (the formations only sink)
    fade_end = c.clouds.fade_end * c.clouds.far_radius
    slide = 2.0 ** float(u["rings"][0][3]) - 1.0
    visible = visible_patches(r.mesh, planes, frame.origin, c.clouds.height, bound, eye=eye, fade_end=fade_end, slide=slide, rise=rise)
    levels = edge_levels(r.mesh.patch_min[visible], frame.origin, c.clouds.height, eye, float(u["focal_px"]), c.clouds.edge_px)
    far = levels.max(axis=1) < FAR_MARGIN.value
    rings = u["rings"][: frame.level_count]
    todo = [
        (lv, ring_variant(rings[lv, :2], rings[lv - 1, :2], float(rings[lv, 2])), rings[lv, :2], float(rings[lv, 2])) for lv in range(1, len(rings))
    ]
    draws = ring_draws(r.ring, todo, planes, c.clouds.height, bound, eye, fade_end, fogged_test(c, eye), rise=rise)
    return visible, levels, far, draws


def cells(draws) -> set:
    """(level, first index) of every cell (6 indices) of (first, count, level) runs."""
    return {(lv, i) for first, count, lv in draws for i in range(first, first + count, 6)}


@pytest.mark.parametrize("name", list(CAMERAS))
def test_culling_pass_keeps_what_the_reference_keeps(scene, name):
    c = cfg(*CAMERAS[name])
    scene.render(c)
    got = scene.last_frame.culled()
    visible, levels, far, draws = reference(scene, c)
    near_ids, far_ids = set(got.near_ids.tolist()), set()
    # the far patches, by their corner lattice indices back to patch ids
    by_corners = {tuple(v): i for i, v in enumerate(scene.renderer.mesh.corner_index[:, [0, 1, 2, 0, 2, 3]].tolist())}
    far_ids = {by_corners[tuple(t)] for t in got.far_corners.tolist()}
    kept = near_ids | far_ids
    assert len(kept) == got.near + got.far  # no patch twice
    missing = set(visible.tolist()) - kept
    assert not missing, f"{len(missing)} visible patches culled"
    # a few more kept than the reference (float32 slack), not everything
    assert len(kept) <= len(visible) * 1.03 + 20, (len(kept), len(visible))
    assert len(kept) < scene.renderer.mesh.patches or name == "down"
    # the same tessellated / far choice, except where a level is within rounding of the margin
    clear = np.abs(levels.max(axis=1) - FAR_MARGIN.value) > 1e-4
    ref_near = set(visible[~far & clear].tolist())
    ref_far = set(visible[far & clear].tolist())
    assert ref_near <= near_ids and ref_far <= far_ids
    # every ring cell the reference draws is drawn, and not much more
    want, have = cells(draws), cells(got.rings)
    assert want <= have, f"{len(want - have)} visible ring cells culled"
    assert len(have) <= len(want) * 1.05 + 64
    if name in ("default", "high", "rim"):
        assert want  # rings in view
    if name == "foggy":  # the fog culls rings the frustum keeps
        planes = scene.last_frame.uniforms["frustum"].astype(np.float64)
        r, frame = scene.renderer, scene.last_frame
        rings = frame.uniforms["rings"][: frame.level_count]
        todo = [
            (lv, ring_variant(rings[lv, :2], rings[lv - 1, :2], float(rings[lv, 2])), rings[lv, :2], float(rings[lv, 2]))
            for lv in range(1, len(rings))
        ]
        unfogged = ring_draws(
            r.ring,
            todo,
            planes,
            c.clouds.height,
            displacement_bound(c.clouds, r.spread),
            frame.camera.position,
            c.clouds.fade_end * c.clouds.far_radius,
            rise=displacement_bound(c.clouds, r.spread) - c.clouds.formations,
        )
        assert len(cells(unfogged)) > 1.5 * len(have)


@pytest.fixture(scope="module")
def coarse(ctx):
    s = Scene.open(ctx, cfg("clouds.ring_cell=2"))
    yield s
    s.close()


@pytest.mark.parametrize("name", ["default", "high", "down", "moved", "below"])
def test_with_2_m_rings_the_culling_pass_keeps_what_the_reference_keeps(coarse, name):
    """The rings of clouds.ring_cell = 2 (the other ring cell: four times the cells, the plane
    sliding by up to 1 m as it morphs by one doubling): the same agreement with the reference."""
    c = cfg("clouds.ring_cell=2", *CAMERAS[name])
    coarse.render(c)
    got = coarse.last_frame.culled()
    assert float(coarse.last_frame.uniforms["rings"][0][3]) == 1.0  # one doubling, 1 m to 2 m
    visible, _, _, draws = reference(coarse, c)
    by_corners = {tuple(v): i for i, v in enumerate(coarse.renderer.mesh.corner_index[:, [0, 1, 2, 0, 2, 3]].tolist())}
    kept = set(got.near_ids.tolist()) | {by_corners[tuple(t)] for t in got.far_corners.tolist()}
    assert not set(visible.tolist()) - kept
    assert len(kept) <= len(visible) * 1.03 + 20, (len(kept), len(visible))
    want, have = cells(draws), cells(got.rings)
    assert want <= have, f"{len(want - have)} visible ring cells culled"
    assert len(have) <= len(want) * 1.05 + 64
    if name in ("default", "high"):
        assert want


def test_tessellated_draws_stay_under_the_vertex_limit(scene):
    # a 1-pixel edge target from close by: many patches at high levels, split into several draws
    c = cfg(*view(0, 2, 0, 0, -30), "clouds.edge_px=1")
    scene.render(c)
    got, frame = scene.last_frame.culled(), scene.last_frame
    assert len(got.near_draws) >= 2, got.near_draws
    levels = edge_levels(
        scene.renderer.mesh.patch_min[got.near_ids],
        frame.origin,
        c.clouds.height,
        frame.camera.position,
        float(frame.uniforms["focal_px"]),
        c.clouds.edge_px,
    )
    bound = tess_vertex_bound(levels, float(frame.uniforms["max_level"]))
    at = 0
    for first, count in got.near_draws:  # consecutive runs covering the whole list
        assert first == at
        assert bound[first : first + count].sum() <= TESS_VERTICES_PER_DRAW
        at += count
    assert at == got.near


def test_the_near_list_is_nearest_first(scene):
    """Patches are kept in a fixed order, nearest the middle of the camera's snap cell first:
    the tessellated patches reach the depth test front to back without a sort."""
    c = cfg(*view(0.9, 6, 1.3, 20, -40), "clouds.edge_px=4")
    scene.render(c)
    got = scene.last_frame.culled()
    mins = scene.renderer.mesh.patch_min[got.near_ids].astype(float) + 0.5 + np.array(scene.last_frame.origin)
    d = np.hypot(mins[:, 0] - 0.9, mins[:, 1] - 1.3)
    assert got.near > 50
    assert np.all(np.diff(d) > -2.9)  # never more than the snap cell's diagonal out of order


@pytest.mark.parametrize("name", ["default", "rim", "high", "level", "below", "foggy"])
def test_culling_off_draws_the_same_picture(scene, name):
    c = cfg(*CAMERAS[name])
    culled = scene.render(c).astype(int)
    kept = scene.last_frame.culled()
    assert kept.near + kept.far < scene.renderer.mesh.patches  # the culling pass did cull
    everything = scene.render(c, keep_all=True).astype(int)
    assert scene.last_frame.culled().near + scene.last_frame.culled().far == scene.renderer.mesh.patches
    diff = np.abs(culled - everything).max(axis=-1)
    assert (diff > 2).mean() < 2e-4, f"{(diff > 2).sum()} pixels differ"
    assert diff.max() <= 24  # and none by much (a tie in depth between a patch and its neighbour at most)


@pytest.mark.parametrize("path", ["multi", "single"])
def test_fallback_draw_paths_render_the_same(ctx, scene, path):
    """A device without drawIndirectCount (fixed slots, unused ones draw nothing) or without
    multiDrawIndirect (one indirect draw a slot) renders the same frame."""
    if path == "multi" and "multiDrawIndirect" not in ctx.features:
        pytest.skip("the device has no multiDrawIndirect")
    c = cfg(*CAMERAS["default"])
    want = scene.render(c)
    other = Scene.open(ctx, c, draw_path=path)
    try:
        assert other.renderer.draw_path == path
        got = other.render(c)
    finally:
        other.close()
    np.testing.assert_array_equal(got, want)


def test_commands_are_recorded_once_until_something_changes(ctx):
    s = Scene.open(ctx, cfg())
    fresh = None
    try:
        base = cfg(*CAMERAS["default"])
        for i in range(6):  # time and camera change only the uniforms
            s.render(apply_overrides(base, [f"render.time={i / 30}", f"camera.position={i * 0.7},20,{-i}"]))
        assert s.frames.recordings == 1
        # the fog colour is the render pass's clear colour: recorded again, and right
        pink = apply_overrides(base, ["fog.color=1,0.4,0.8"])
        got = s.render(pink)
        assert s.frames.recordings == 2
        s.render(apply_overrides(pink, ["clouds.layers=1.5:0.4"]))  # another pipeline (layer count)
        assert s.frames.recordings == 3
        got = s.render(pink)
        fresh = Scene.open(ctx, pink)
        np.testing.assert_array_equal(got, fresh.render(pink))
    finally:
        s.close()
        if fresh is not None:
            fresh.close()


def test_an_unavailable_draw_path_is_refused(ctx):
    from vkclouds.renderer.clouds import CloudRenderer

    with pytest.raises(ValueError, match="unknown draw path"):
        CloudRenderer(ctx, None, None, 1, radius=10, draw_path="sideways")
