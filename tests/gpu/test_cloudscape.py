"""The cloudscape from any height: the aperiodic lookup (no period in any direction), the
formations, the painted weather map and the formations' shadows (glsl/include/sea.glsl,
glsl/include/tiles.glsl)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from vkclouds.config import Config, apply_overrides
from vkclouds.renderer.scene import Scene

N = 512


FAR_FOG = ["fog.start=20000", "fog.end=50000", "background.enabled=false"]


def cfg(*sets, w=N, h=N):
    return apply_overrides(Config(), [f"render.width={w}", f"render.height={h}", "render.msaa=1", *sets]).validate()


def down(height: float) -> list[str]:
    return [f"camera.position=0,{height},0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-89.9"]


def grey(ctx, c) -> np.ndarray:
    s = Scene.open(ctx, c)
    try:
        return s.render(c)[..., :3].astype(np.float64).mean(axis=2)
    finally:
        s.close()


def depth(ctx, c) -> np.ndarray:
    s = Scene.open(ctx, c)
    try:
        return s.render_aovs(c, ("depth",))["depth"]
    finally:
        s.close()


def autocorrelation_max(img: np.ndarray, lo: float, hi: float) -> tuple[float, tuple[int, int]]:
    """The largest normalised autocorrelation of ``img`` over every lag vector from ``lo`` to
    ``hi`` pixels long, in every direction (each lag's overlap normalised by its own energies),
    and that lag (rows, columns)."""
    x = img - img.mean()
    h, w = x.shape
    shape = (2 * h, 2 * w)
    ones = np.ones_like(x)

    def corr(a, b):
        return np.fft.irfft2(np.fft.rfft2(a, shape) * np.conj(np.fft.rfft2(b, shape)), shape)

    num, e1, e2, count = corr(x, x), corr(x * x, ones), corr(ones, x * x), corr(ones, ones)
    r = num / np.sqrt(np.maximum(e1 * e2, 1e-12))
    dy = np.broadcast_to(np.fft.fftfreq(shape[0], 1 / shape[0])[:, None], shape)
    dx = np.broadcast_to(np.fft.fftfreq(shape[1], 1 / shape[1])[None, :], shape)
    d = np.hypot(dy, dx)
    ok = (d >= lo) & (d <= hi) & (count > 0.25 * h * w) & (dy >= 0)
    i = int(np.argmax(np.where(ok, r, -2.0)))
    return float(r.flat[i]), (int(dy.flat[i]), int(dx.flat[i]))


def period_px(c, layer, height: float) -> float:
    m_per_px = 2 * height * math.tan(math.radians(c.camera.fov / 2)) / N
    return 100.0 / (c.clouds.tiling[0] * layer.tiling) / m_per_px


def visible(c, layer, period: float) -> bool:
    """Whether a layer shows at all there: its cells (the volume's 8 a period) span at least
    twice clouds.band_px (below, the band limit fades it to its mean: nothing left to repeat),
    and half its period is more than a few pixels (the picture's own smoothness)."""
    return period / 8 >= 2 * c.clouds.band_px and period / 2 >= 4


@pytest.mark.parametrize("height", [300, 700, 1500])
def test_no_period_shows_in_any_direction(ctx, height):
    """Straight down from 300 m, 700 m and 1.5 km (the fog pushed out), with clouds.aperiodic:
    over every lag vector 0.5 to 4 periods long of every layer that shows there, in every
    direction, the picture's normalised autocorrelation is at most 0.3. Each layer alone, and
    the default two together."""
    base = [*down(height), *FAR_FOG, "clouds.aperiodic=true", "clouds.coverage=0", "clouds.formations=0"]
    c = cfg(*base)
    checked = 0
    for layer in c.clouds.layers:
        period = period_px(c, layer, height)
        if not visible(c, layer, period):
            continue
        for sets in ([], [f"clouds.layers={layer.tiling}:1"]):
            img = grey(ctx, cfg(*base, *sets))
            r, lag = autocorrelation_max(img, 0.5 * period, min(4 * period, N / 2))
            assert r <= 0.3, (height, layer, sets, lag, r)
            checked += 1
    assert checked or height == 1500


def test_the_periodic_lookup_fails_the_same_measure(ctx):
    """The control: today's (turned, offset, periodic) lookup repeats at one period of the first
    layer, turned: the measure above sees it in every direction."""
    c = cfg(*down(700), *FAR_FOG, "clouds.coverage=0", "clouds.formations=0")
    period = period_px(c, c.clouds.layers[0], 700)
    r, lag = autocorrelation_max(grey(ctx, c), 0.5 * period, 4 * period)
    assert r > 0.6, (r, lag)


def blurred(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """``img`` less its mean under a Gaussian blur of ``sigma_px`` (periodic edges)."""
    h, w = img.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    g = np.exp(-2 * (math.pi * sigma_px) ** 2 * (fx * fx + fy * fy))
    return np.fft.irfft2(np.fft.rfft2(img - img.mean()) * g, img.shape)


def blurred_share(img: np.ndarray, sigma_px: float) -> float:
    """The standard deviation the picture keeps under a Gaussian blur of ``sigma_px``."""
    b = blurred(img, sigma_px)
    m = int(3 * sigma_px)
    return float(b[m:-m, m:-m].std() / img[m:-m, m:-m].std())


def relief_envelope(img: np.ndarray, puff_px: float) -> np.ndarray:
    """How much relief the picture shows around each pixel: the local contrast of the puffs
    (the picture less its blur over a few puffs, squared, blurred over as much again), which the
    coverage field's clearings calm; cropped off the blur's periodic edges."""
    fine = img - img.mean() - blurred(img, 2 * puff_px)
    env = np.sqrt(np.maximum(blurred(fine * fine, 2 * puff_px) + (fine * fine).mean(), 0.0))
    m = int(6 * puff_px)
    return env[m:-m, m:-m]


COVERAGE_VIEW = [*down(700), *FAR_FOG, "clouds.formations=0", "clouds.coverage=1", "clouds.coverage_scale=150"]


@pytest.mark.parametrize("aperiodic", [True, False])
def test_the_coverage_field_does_not_repeat(ctx, aperiodic):
    """The coverage field's clearings (here 150 m a period, so that a straight-down view from
    700 m holds several) seen as the relief's envelope: over every lag vector of 0.5 periods and
    more, in every direction, its normalised autocorrelation is at most 0.3 with
    clouds.aperiodic; the periodic lookup (the control) repeats at its period."""
    c = cfg(*COVERAGE_VIEW, f"clouds.aperiodic={str(aperiodic).lower()}")
    period = period_px(c, c.clouds.layers[0], 700) * c.clouds.coverage_scale / (100.0 / c.clouds.tiling[0])
    env = relief_envelope(grey(ctx, c), period_px(c, c.clouds.layers[0], 700) / 8)
    r, lag = autocorrelation_max(env, 0.5 * period, env.shape[0] / 2)
    if aperiodic:
        assert r <= 0.3, (lag, r)  # (0.26 on lavapipe)
    else:
        assert r > 0.5, (lag, r)  # (0.63 on lavapipe)


def test_formations_show_from_700_m(ctx):
    """Straight down from 700 m with the defaults, the heaps and valleys show: the picture
    blurred over 40 m keeps at least a quarter of its standard deviation; the seed's carpet
    (clouds.formations = 0) keeps what its puffs leave, under a sixth."""
    focal = N / (2 * math.tan(math.radians(Config().camera.fov) / 2))
    sigma = 40.0 * focal / 700.0
    assert blurred_share(grey(ctx, cfg(*down(700), *FAR_FOG)), sigma) >= 0.25
    assert blurred_share(grey(ctx, cfg(*down(700), *FAR_FOG, "clouds.formations=0")), sigma) < 1 / 6


def test_from_1500_m_the_sea_still_shows_clouds(ctx):
    """Straight down from 1.5 km the formations are what shows: the picture has texture (not a
    flat disc), where the carpet alone is flat."""
    base = [*down(1500), *FAR_FOG, "clouds.aperiodic=true"]
    assert grey(ctx, cfg(*base, "clouds.formations=40")).std() > 4.0
    assert grey(ctx, cfg(*base, "clouds.formations=0")).std() < 3.0


def relief(d: np.ndarray) -> float:
    k = 16
    h, w = (n // k * k for n in d.shape)
    d = d[:h, :w]
    return float(np.abs(d - d.reshape(h // k, k, w // k, k).mean(axis=(1, 3)).repeat(k, 0).repeat(k, 1)).mean())


def test_a_weather_map_calms_where_it_is_black(ctx, tmp_path):
    """A map black on its left half (x < 0 in the world, with weather_origin and
    weather_extent placing it around the camera): there the relief is at most a fifth of the
    other half's, and the border lies where the map puts it; a numpy array through the API
    draws the same."""
    a = np.full((64, 64), 255, np.uint8)
    a[:, :32] = 0
    path = tmp_path / "half.png"
    Image.fromarray(a).save(path)
    # the map's x = 0 .. 400 m, its border at x = 200 - 300 = -100 m
    sets = [*down(300), *FAR_FOG, f"clouds.weather_map={path}", "clouds.weather_origin=-300,-200", "clouds.weather_extent=400,400"]
    d = grey(ctx, cfg(*sets))  # the relief as it shows: the light's local contrast
    m_per_px = 2 * 300 * math.tan(math.radians(30)) / N
    border = int(round(N / 2 + (-100.0) / m_per_px))  # the column of world x = -100 m
    calm, rough = relief(d[:, : border - 16]), relief(d[:, border + 16 :])
    assert calm <= rough / 5, (calm, rough)
    # the border: columns just left of it calm, just right of it not
    assert relief(d[:, border - 48 : border - 16]) <= rough / 5
    assert relief(d[:, border + 16 : border + 48]) > rough / 2
    # the same map from the Python API (a numpy array)
    from vkclouds.api import Renderer

    # (the default preset, objects and all; the array alone, no file, against the file)
    overrides = dict(x.split("=", 1) for x in sets)
    no_file = {k: v for k, v in overrides.items() if k != "clouds.weather_map"}
    with Renderer(overrides=overrides, width=N, height=N, msaa=1) as r:
        from_file = r.render()[..., :3].astype(np.float64)
    with Renderer(overrides=no_file, width=N, height=N, msaa=1) as r:
        r.set_weather(a)
        from_array = r.render()[..., :3].astype(np.float64)
        r.set_weather(None)  # back to no map: the relief everywhere
        none = r.render()[..., :3].astype(np.float64)
    assert np.abs(from_array - from_file).max() <= 1.0
    assert np.abs(none - from_file).mean() > 5.0


def test_shadows_darken_the_heaps_away_from_a_low_sun(ctx):
    """At a sunset sun (8 degrees), the formations' sides away from the sun are darker with
    light.shadows on than off; at noon (60 degrees) the picture changes by at most 1/255 on
    average."""
    base = ["camera.position=0,300,0", "camera.look_at=none", "camera.pitch=-25", *FAR_FOG, "clouds.aperiodic=true", "clouds.formations=40"]

    def pic(*more):
        s_cfg = cfg(*base, *more, w=320, h=180)
        s = Scene.open(ctx, s_cfg)
        try:
            return s.render(s_cfg)[..., :3].astype(np.float64)
        finally:
            s.close()

    low = ["light.sun_elevation=8", "light.sun_azimuth=-60"]
    off, on = pic(*low, "light.shadows=0"), pic(*low, "light.shadows=0.9")
    diff = (off - on).mean(axis=2)
    assert (diff >= -0.5).all()  # shadows only darken
    assert (diff > 10).mean() > 0.05, (diff > 10).mean()  # a share of the sea lies in shadow
    noon = ["light.sun_elevation=60"]
    assert np.abs(pic(*noon, "light.shadows=0") - pic(*noon, "light.shadows=0.9")).mean() <= 1.0
