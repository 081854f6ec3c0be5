"""One look at every level of detail: the picture does not depend on how the sea happens to be
tessellated (dense against default tessellation, the 1 m level everywhere against the rings),
no ring boundary shows, the surface never folds over, and no period of the noise repeats."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vkclouds.config import Config, apply_overrides
from vkclouds.renderer.scene import Scene
from vkclouds.scene.layouts import frame_uniforms
from vkclouds.scene.plane import plane_half

W, H = 640, 360


CAMERAS = {
    "default": [],
    "level": ["camera.position=0,3,0", "camera.look_at=none", "camera.yaw=30", "camera.pitch=0"],
    "down25": ["camera.position=0,25,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89"],
    "high": ["camera.position=0,80,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-35"],
    # (beyond the four: grazing across the sea, and looking up from below the layer)
    "grazing": ["camera.position=0,30,0", "camera.look_at=none", "camera.yaw=70", "camera.pitch=-3"],
    # (below the formations' deepest valleys: clouds.formations under the layers' relief)
    "below": ["camera.position=0,-60,0", "camera.look_at=none", "camera.yaw=10", "camera.pitch=20"],
}


def cfg(*sets, w=W, h=H):
    return apply_overrides(Config(), [f"render.width={w}", f"render.height={h}", "render.msaa=1", *sets]).validate()


def down(height: float) -> list[str]:
    return [f"camera.position=0,{height},0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89.9"]


def render(ctx, c):
    s = Scene.open(ctx, c)
    try:
        return s.render(c)[..., :3].astype(np.float64)
    finally:
        s.close()


def mean_diff(a, b) -> float:
    return float(np.abs(a - b).mean())


# the whole cloudscape on: the aperiodic lookup and the shadows over the default formations
LOOK = ["clouds.aperiodic=true", "light.shadows=0.75"]


@pytest.fixture(scope="module", params=[2, 4, "look"], ids=["2m-rings", "4m-rings", "4m-rings-everything"])
def scene(ctx, request):
    """The default sea (4 m rings), the one of clouds.ring_cell = 2, and the default with the
    whole cloudscape on (``scene.sets`` selects it)."""
    sets = LOOK if request.param == "look" else [f"clouds.ring_cell={request.param}"]
    s = Scene.open(ctx, cfg(*sets))
    s.sets = sets
    yield s
    s.close()


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_dense_tessellation_changes_nothing(scene, camera):
    """The default tessellation against one of 4 px edges: within 4/255 on average."""
    a = scene.render(cfg(*scene.sets, *CAMERAS[camera]))[..., :3].astype(np.float64)
    b = scene.render(cfg(*scene.sets, *CAMERAS[camera], "clouds.edge_px=4"))[..., :3].astype(np.float64)
    assert mean_diff(a, b) <= 4.0, (camera, mean_diff(a, b))


@pytest.fixture(scope="module")
def from_above(ctx):
    """Straight down from 300 m and 600 m, 640x640: the sea with each ring cell (2 m is the
    default), and the 1 m level everywhere; by (ring cell, height)."""
    out = {}
    for height in (300, 600):
        fine = render(ctx, cfg(*down(height), "clouds.radius=400", w=640, h=640))
        for ring_cell in (2, 4):
            c = cfg(*down(height), f"clouds.ring_cell={ring_cell}", w=640, h=640)
            out[ring_cell, height] = (render(ctx, c), fine, c)
            # the seed's carpet too: texture without the formations' heaps, whose slopes change
            # the mean grey from one block to the next wherever they fall
            carpet = cfg(*down(height), f"clouds.ring_cell={ring_cell}", "clouds.formations=0", w=640, h=640)
            out["carpet", ring_cell, height] = (render(ctx, carpet), carpet)
        # and the whole cloudscape on (the default 4 m rings)
        fine = render(ctx, cfg(*down(height), *LOOK, "clouds.radius=400", w=640, h=640))
        c = cfg(*down(height), *LOOK, w=640, h=640)
        out["everything", height] = (render(ctx, c), fine, c)
    return out


@pytest.mark.parametrize("ring_cell", [2, 4, "everything"])
@pytest.mark.parametrize("height", [300, 600])
def test_the_rings_look_like_the_finest_level(from_above, height, ring_cell):
    rings, fine, _ = from_above[(ring_cell, height) if ring_cell != "everything" else ("everything", height)]
    assert rings.std() > 3.0  # the sea has texture from up there (not all fog)
    assert mean_diff(rings, fine) <= 3.0, mean_diff(rings, fine)


def _boundary_pairs(c, size: int, block: int = 32):
    """Adjacent 32x32 blocks of a straight-down view, as (a, b, across): ``across`` when the edge
    of a sea level runs between their centres."""
    u = frame_uniforms(c, __import__("vkclouds.scene.camera", fromlist=["Camera"]).Camera.from_config(c.camera), None, 0.79, 64.0)
    half = plane_half(c.clouds.radius, c.clouds.ring_cell)
    levels = int(u["level_count"])
    eye = np.array(c.camera.position, np.float64)
    m_per_px = 2 * eye[1] * math.tan(math.radians(c.camera.fov / 2)) / size
    edges = []  # per level, its square's x and z extent in pixels
    for k in range(levels - 1):
        ox, oz = u["rings"][k][:2]
        cx, cz = ox - eye[0], oz - eye[2]  # the level's centre, relative to the camera
        r = half * 2**k  # level k reaches H 2^k m, whatever its cells
        edges.append(((cx - r) / m_per_px + size / 2, (cx + r) / m_per_px + size / 2, (cz - r) / m_per_px + size / 2, (cz + r) / m_per_px + size / 2))
    n = size // block
    pairs = []
    for i in range(n):
        for j in range(n):
            for di, dj in ((0, 1), (1, 0)):
                if i + di >= n or j + dj >= n:
                    continue
                p0 = np.array([(j + 0.5) * block, (i + 0.5) * block])  # x (columns), y (rows)
                p1 = np.array([(j + dj + 0.5) * block, (i + di + 0.5) * block])
                across = False
                for x0, x1, z0, z1 in edges:
                    inside = [(x0 <= p[0] <= x1) and (z0 <= p[1] <= z1) for p in (p0, p1)]
                    across |= inside[0] != inside[1]
                pairs.append(((i, j), (i + di, j + dj), across))
    return pairs


@pytest.mark.parametrize("ring_cell", [2, 4])
@pytest.mark.parametrize("height", [300, 600])
def test_no_ring_boundary_shows(from_above, height, ring_cell):
    """The mean grey of 32x32 blocks differs across a level's edge no more than between any
    other neighbours (the straight-down view's screen is the plane, so each level's square is
    known in pixels): in the picture, within the spread of its texture, and in its difference
    from the finest level's picture, where the texture cancels and a step at an edge would
    stand out."""
    rings, fine, c = from_above[ring_cell, height]
    pairs = _boundary_pairs(c, 640)

    def steps(img):
        blocks = img.mean(axis=2).reshape(20, 32, 20, 32).mean(axis=(1, 3))
        across = [abs(blocks[a] - blocks[b]) for a, b, x in pairs if x]
        elsewhere = [abs(blocks[a] - blocks[b]) for a, b, x in pairs if not x]
        return np.array(across), np.array(elsewhere)

    carpet, _ = from_above["carpet", ring_cell, height]
    across, elsewhere = steps(carpet)
    assert len(across) >= 8 and len(elsewhere) > 100
    assert across.mean() <= 1.15 * elsewhere.mean(), (across.mean(), elsewhere.mean())
    across, elsewhere = steps(rings - fine)  # (with the formations: the texture cancels)
    assert across.mean() <= elsewhere.mean() + 0.25, (across.mean(), elsewhere.mean())
    assert across.max() <= np.percentile(elsewhere, 99) + 0.5, (across.max(), np.percentile(elsewhere, 99))


def _underside_share(scene, c) -> float:
    """The share of the sea's pixels where the underside of the surface is what a view ray
    meets first: they change when the faces no ray should meet from above are culled."""
    try:
        scene.renderer.face_culling = False
        every = scene.render(c)[..., :3].astype(int)
        scene.renderer.face_culling = True
        culled = scene.render(c)[..., :3].astype(int)
    finally:
        scene.renderer.face_culling = True
    assert scene.last_frame.faces is not None  # from 25 m the camera is above every point the sea can reach
    return float(np.any(every != culled, axis=2).mean())


@pytest.mark.parametrize("edge_px", [36, 4, 2])
def test_the_surface_never_folds_over(scene, edge_px):
    """From 25 m straight down, at any tessellation density, no pixel shows the surface's
    underside (the issue allows 1 %; a height field has none)."""
    share = _underside_share(scene, cfg(*scene.sets, *CAMERAS["down25"], f"clouds.edge_px={edge_px}"))
    assert share <= 0.001, share


def test_no_period_of_the_noise_shows_from_600_m(from_above):
    """Straight down from 600 m, the grey image's normalised autocorrelation at one period of
    each layer, along x and along z, is at most 0.25 (the layers are turned and offset against
    each other and the axes)."""
    rings, _, c = from_above[2, 600]
    grey = rings.mean(axis=2)
    x = grey - grey.mean()
    m_per_px = 2 * 600 * math.tan(math.radians(c.camera.fov / 2)) / 640
    for layer in c.clouds.layers:
        lag = int(round(100.0 / (c.clouds.tiling[0] * layer.tiling) / m_per_px))
        for u, v in ((x[:, :-lag], x[:, lag:]), (x[:-lag], x[lag:])):
            r = float((u * v).mean() / math.sqrt((u * u).mean() * (v * v).mean()))
            assert r <= 0.25, (layer, lag, r)


def test_without_the_turns_the_period_shows(ctx):
    """The same measure sees the repetition when the layers are not turned (so the test above
    can fail)."""
    c = cfg(*down(600), "clouds.rotation=0", "clouds.twist=0", "clouds.coverage=0", "clouds.formations=0", w=640, h=640)
    grey = render(ctx, c).mean(axis=2)
    x = grey - grey.mean()
    m_per_px = 2 * 600 * math.tan(math.radians(c.camera.fov / 2)) / 640
    lag = int(round(100.0 / (c.clouds.tiling[0] * c.clouds.layers[0].tiling) / m_per_px))
    r = float((x[:, :-lag] * x[:, lag:]).mean() / (x * x).mean())
    assert r > 0.4, r


def test_the_coverage_field_opens_clearings(ctx):
    """Where the coverage field is low the sea calms: over a view hundreds of metres across, the
    relief's local contrast varies far more with the field than without it, and drops to a
    fraction of the open sea's in the clearings."""
    sets = [*down(400), "fog.start=20000", "fog.end=30000", "clouds.coverage_scale=300"]

    def local_contrast(*more):
        grey = render(ctx, cfg(*sets, *more, w=512, h=512)).mean(axis=2)
        return grey.reshape(16, 32, 16, 32).std(axis=(1, 3))

    calm = local_contrast("clouds.coverage=1", "clouds.clearings=0.5")
    even = local_contrast("clouds.coverage=0")
    assert even.min() > 2.0  # relief everywhere without the field
    assert calm.min() < 0.4 * even.min(), (calm.min(), even.min())
    assert np.std(calm) > 2 * np.std(even), (np.std(calm), np.std(even))
