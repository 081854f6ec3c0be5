"""Colour management (vkclouds/display.py, vkclouds/renderer/display.py): an OpenColorIO
display/view transform baked to a 3D LUT and applied on the GPU in the display pass, tested
against OCIO's own CPU processor on a ramp of colours; the default keeps today's pictures; a
preset can choose a view; a studio's config through --ocio-config or $OCIO; bad names are one
line each."""

from __future__ import annotations

import numpy as np

from vkclouds.display import shaper, shaper_inverse  # noqa: E402


def test_shaper_round_trips_and_puts_black_on_the_grid():
    x = np.concatenate([[0.0], 2.0 ** np.linspace(-20, 7.7, 500)])
    assert np.allclose(shaper_inverse(shaper(x)), x, rtol=1e-9, atol=1e-15)
    assert shaper(0.0) == 0.0 and abs(shaper(222.8609) - 1) < 1e-4 and shaper(1e4) == 1.0
    assert np.all(np.diff(shaper(x)) > 0)
