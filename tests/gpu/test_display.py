"""Colour management (vkclouds/display.py, vkclouds/renderer/display.py): an OpenColorIO
display/view transform baked to a 3D LUT and applied on the GPU in the display pass, tested
against OCIO's own CPU processor on a ramp of colours; the default keeps today's pictures; a
preset can choose a view; a studio's config through --ocio-config or $OCIO; bad names are one
line each."""

from __future__ import annotations

import numpy as np
import pytest
from support.display import ACES

from vkclouds.display import resolve_view  # noqa: E402


def _ramp(saturated: bool = False) -> np.ndarray:
    """Scene-linear colours [64, 256, 4]: a grey ramp from 0 over 20 stops to 64, tinted ramps,
    the darkest blacks finely, random colours up to 200; their saturation (1 - min/max) at most
    0.75 (the random ones 0.6), or with ``saturated`` pure primaries and colours at the gamut's edge too."""
    rng = np.random.default_rng(7)
    stops = np.concatenate([[0.0], 2.0 ** np.linspace(-14, 6, 255)])
    tints = [(1, 1, 1), (1, 0.5, 0.25), (0.3, 0.6, 1), (1, 0.9, 0.2), (0.2, 1, 0.5), (0.8, 0.2, 1)]
    if saturated:
        tints += [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0.5, 0), (0, 0.3, 1)]
    rows = [stops[:, None] * np.asarray(t, float) for t in tints]
    rows.append(np.linspace(0, 0.01, 256)[:, None] * np.ones(3))  # the blacks, finely
    while len(rows) < 64:
        c = rng.uniform(0, 1, (256, 3)) ** 3
        if not saturated:
            top = c.max(axis=1, keepdims=True)
            c = np.maximum(c, 0.4 * top)  # saturation <= 0.6
        rows.append(c * rng.choice([1, 4, 200]))
    rgb = np.stack(rows)
    return np.concatenate([rgb, np.ones(rgb.shape[:2] + (1,))], axis=2).astype(np.float16)


def _gpu(ctx, view, ramp):
    from vkclouds.gpu import one_time_commands
    from vkclouds.gpu.targets import HDR_FORMAT, OffscreenTarget
    from vkclouds.renderer.display import DisplayPass

    h, w = ramp.shape[:2]
    target = OffscreenTarget(ctx, w, h, color_format=HDR_FORMAT, sampled=True)
    try:
        target.color.upload(ramp, final_layout="VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
        display = target.keep(DisplayPass(ctx, target, view.bake()))
        with one_time_commands(ctx, "the display pass") as cmd:
            display.record(cmd)
        return display.readback()
    finally:
        target.close()


def _errors(ctx, dv, colours) -> np.ndarray:
    got = _gpu(ctx, dv, colours).astype(int)
    want = np.floor(np.clip(dv.apply(colours[..., :3].astype(np.float32)), 0, 1) * 255 + 0.5).astype(int)
    assert np.all(got[..., 3] == 255)
    return np.abs(got[..., :3] - want)


@pytest.mark.parametrize(
    "display,view,saturated",
    [
        ("sRGB - Display", ACES, False),
        ("Display P3 - Display", "ACES 2.0 - SDR 100 nits (P3 D65)", False),
        ("sRGB - Display", "Un-tone-mapped", True),
        ("sRGB - Display", "Video (colorimetric)", True),
    ],
)
def test_the_gpu_pass_matches_ocio_cpu_processor(ctx, display, view, saturated):
    """Within one 8-bit step of OCIO's CPU processor on every colour of the ramp. (ACES 2.0's
    gamut compressor bends sharply at the gamut's edge, which a 65^3 LUT follows only to about
    14/255 for pure primaries past 1.0: its ramp keeps to saturations up to 0.75, beyond the
    clouds' colours, which the next test takes from real frames.)"""
    err = _errors(ctx, resolve_view(view, display), _ramp(saturated))
    assert err.max() <= 1, (err.max(), np.unravel_index(err.argmax(), err.shape))
    assert (err == 0).mean() > 0.9


@pytest.mark.parametrize("preset", ["default", "sunset", "dawn", "night"])
def test_real_frames_through_aces_match_ocio(ctx, preset):
    import vkclouds

    frame = vkclouds.render(width=128, height=64, msaa=1, hdr=True, preset=preset).astype(np.float16)
    assert _errors(ctx, resolve_view(ACES, "sRGB - Display"), frame).max() <= 1
