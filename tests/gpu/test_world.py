"""Fog beyond the mesh, background clouds, world objects and presets, on lavapipe."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from support.oracles import cloud_surface
from support.world import H, W, render

from vkclouds.config import Config, WorldObject, apply_overrides
from vkclouds.presets import load_preset
from vkclouds.scene.camera import Camera

PILLAR = WorldObject("box", (0.0, -40.0, -150.0), (12.0, 90.0, 12.0), (1.0, 0.15, 0.15))


# level view at a red pillar 150 m away, far beyond the drawn sea (60 m: a 32 m plane and one
# ring of 2 m cells, whose blocks the culling pass keeps to little beyond the fade; the coarser
# blocks of the default 4 m cells reach 30 m further in the fog's colour, over the pillar's foot
# that the test reads without the estimate); no distance fog, no background
PILLAR_VIEW = [
    "clouds.formations=0",  # (the carpet at the plane, so that the pillar's foot stays in view)
    "clouds.radius=32",
    "clouds.ring_cell=2",
    "camera.position=0,40,0",
    "camera.look_at=0,0,-150",
    "fog.start=5000",
    "fog.end=6000",
    "background.enabled=false",
    f"render.width={W}",
    f"render.height={H}",
    "render.msaa=1",
    "clouds.far_radius=60",
]


def pillar_cfg(*sets):
    return replace(apply_overrides(Config(), [*PILLAR_VIEW, *sets]), objects=(PILLAR,))


def fog_rgb(cfg):
    return np.round(np.asarray(cfg.fog.color) * 255).astype(int)


def row_of(cfg, y, z=-144.0):
    cam = Camera.from_config(cfg.camera)
    return cam.project(np.array([0.0, y, z]), W, H)[1]


def test_pillar_beyond_the_mesh_sinks_into_the_estimated_clouds(ctx):
    cfg = pillar_cfg()
    img, volume, mean = render(ctx, cfg)
    surface = float(cloud_surface(cfg, volume, mean, 0.0, -144.0))  # the pillar's front face
    col = img[:, W // 2]
    fog = fog_rgb(cfg)
    below = int(np.ceil(row_of(cfg, surface - cfg.fog.band - 1.0)))  # fully under the band
    above = int(np.floor(row_of(cfg, surface + 4.0)))  # well above the surface
    top = int(np.ceil(row_of(cfg, 40.0)))  # inside the pillar, under its top (50 m)
    # down to where the sea (far radius 60 m, faded out by 55 m) could rise in front of the pillar
    from vkclouds.scene.layouts import displacement_bound

    c = cfg.clouds
    spread = max(mean - volume.min(), volume.max() - mean)
    rim = int(np.floor(row_of(cfg, c.height + displacement_bound(c, spread), -c.fade_end * c.far_radius)))
    assert top < above < below < rim - 3
    # under the estimated surface: the solid fog colour, within 2/255
    assert np.abs(col[below:rim] - fog).max() <= 2, (surface, col[below:rim][:5])
    # well above it: the lit red pillar, nothing like the fog
    assert (col[top:above, 0] > col[top:above, 1] + 60).all()
    # without the estimate the same pixels are the pillar: it is the fog that hides them
    off, _, _ = render(ctx, pillar_cfg("fog.clouds=false"))
    assert (off[below:rim, W // 2, 0] > off[below:rim, W // 2, 1] + 60).all()


def _disappears(img):
    """Lowest row of the centre column that still shows the red pillar."""
    col = img[:, W // 2]
    red = np.nonzero(col[:, 0] > col[:, 1] + 60)[0]
    return int(red.max())


def test_fog_agrees_with_the_real_clouds(ctx):
    """The same view with the sea reaching past the pillar (far radius 4 km: the estimate is off
    there and the real clouds hide it) and with a 60 m sea (the estimate hides it). The tolerance: the estimate is taken at one
    point, the pillar's face, and is the vertical part of the displacement only; the mesh in front
    moves along tilted normals and hides the pillar from its nearest crest along the line of
    sight. Both differ by at most the displacement bound (the measured spread times the layers'
    displacement), projected at that distance, plus the fade band."""
    from vkclouds.scene.layouts import displacement_bound

    near = pillar_cfg()
    img_fog, volume, mean = render(ctx, near)
    far = pillar_cfg("clouds.far_radius=4000")
    img_mesh, _, _ = render(ctx, far)
    a, b = _disappears(img_fog), _disappears(img_mesh)
    spread = max(mean - volume.min(), volume.max() - mean)
    bound = displacement_bound(near.clouds, spread) + near.fog.band
    focal = Camera.from_config(near.camera).focal_px(H)
    tol = focal * bound / 144.0
    print(f"pillar disappears at row {a} (fog estimate) vs {b} (mesh), tolerance {tol:.1f} px")
    assert abs(a - b) <= tol, (a, b, tol)
    assert b < H - 5  # and the mesh does hide it


def test_background_clouds_never_cover_the_world_but_show_in_the_sky(ctx):
    base = apply_overrides(load_preset("default"), [f"render.width={W}", f"render.height={H}", "render.msaa=1"])
    with_bg, _, _ = render(ctx, base)
    without, _, _ = render(ctx, apply_overrides(base, ["background.enabled=false"]))
    no_objects, _, _ = render(ctx, replace(apply_overrides(base, ["background.enabled=false"]), objects=()))
    objects = np.any(without != no_objects, axis=2)
    assert objects.sum() > 500  # the platform and the pillars are in view
    np.testing.assert_array_equal(with_bg[objects], without[objects])
    sky_changed = np.any(with_bg != without, axis=2) & ~objects
    assert sky_changed.sum() > 300  # the background clouds show, against the sky
    # and only where nothing of the world is drawn: not over the cloud plane near the camera
    assert not sky_changed[-H // 3 :].any()


def _edge_brightness(ctx, sun_azimuth):
    sets = [
        f"render.width={W}",
        f"render.height={H}",
        "render.msaa=1",
        "camera.position=0,10,0",
        "camera.look_at=0,40,-500",
        "background.count=1",
        "background.azimuth=0",
        "background.distance=500",
        "background.height=0",
        "light.sky_zenith=0,0,0",
        "light.sky_horizon=0,0,0",
        "fog.color=0,0,0",
        "light.sun_elevation=22",
        f"light.sun_azimuth={sun_azimuth}",
        "clouds.radius=20",
        "clouds.displacement=0",
    ]
    cfg = apply_overrides(Config(), sets)
    img, _, _ = render(ctx, cfg)
    # the same frame with an empty billboard (with none, the fog would cull the far sea, which a
    # billboard's bottom hides: a different sea behind it)
    off, _, _ = render(ctx, apply_overrides(cfg, ["background.coverage=0"]))
    cloud = np.any(np.abs(img - off) > 3, axis=2)
    interior = cloud.copy()
    for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1), (2, 0), (-2, 0), (0, 2), (0, -2)):
        interior &= np.roll(cloud, (dy, dx), axis=(0, 1))
    edge = cloud & ~interior
    lum = img.astype(float) @ [0.2126, 0.7152, 0.0722]
    return lum[edge].mean(), lum[interior].mean(), edge.sum()


def test_background_transmission_is_brighter_at_thin_edges_towards_the_sun(ctx):
    towards_edge, towards_core, n = _edge_brightness(ctx, 0.0)  # the sun behind the cloud
    away_edge, away_core, _ = _edge_brightness(ctx, 180.0)  # the sun behind the camera
    assert n > 50
    assert towards_edge > away_edge + 15
    # it is the thin edges that light up: more than the thick middle does
    assert towards_edge - away_edge > towards_core - away_core


def test_the_sea_rim_is_invisible(ctx):
    """Where the last level fades out (a 60 m sea here, so that its rim is in view) nothing but
    the fog colour shows."""
    w, h = 640, 360
    cfg = replace(
        apply_overrides(Config(), [f"render.width={w}", f"render.height={h}", "render.msaa=1", "background.enabled=false", "clouds.far_radius=60"]),
        objects=(),
    )
    img, volume, mean = render(ctx, cfg)
    from vkclouds.scene.layouts import displacement_bound

    cam = Camera.from_config(cfg.camera)
    spread = max(mean - volume.min(), volume.max() - mean)
    c = cfg.clouds
    # rows between the highest the faded-out rim can reach and the sky's fog band just below the horizon
    # (the formations only sink: the layers alone rise)
    rise = displacement_bound(replace(c, formations=0.0), spread)
    rim_top = cam.project(np.array([0.0, c.height + rise, -c.fade_end * c.far_radius]), w, h)[1]
    horizon = cam.project(cam.pos + np.array([0.0, -0.03, -1.0]) * 1000, w, h)[1]
    rows = slice(int(np.ceil(horizon)) + 1, int(np.floor(rim_top)))
    assert rows.stop - rows.start >= 5
    band = img[rows]
    assert np.abs(band - fog_rgb(cfg)).max() <= 3
