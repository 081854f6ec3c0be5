"""The time of day (vkclouds/scene/daylight.py): the sun's direction per hour against an
independent solar model (rotating the sun's equatorial direction into the horizon frame), the
moon at night, colour keys that blend continuously round the clock (no step between frames of a
day cycle), presets that edit the keys, and rendered frames of a day."""

from __future__ import annotations

import numpy as np


def test_a_day_cycle_animates_without_steps(tmp_path):
    """Frames of a day (light.day_speed hours per second) every 3 minutes across sunset, where
    the sun hands over to the moon: no frame jumps from the one before by more than the
    neighbouring frames do; noon is far brighter than midnight."""
    import vkclouds

    with vkclouds.Renderer(width=48, height=27, msaa=1, overrides={"light.time_of_day": 0, "light.day_speed": 1}) as r:
        frames = [r.render(time=t).astype(float) for t in np.arange(17.5, 18.51, 0.05)]
        noon, midnight = r.render(time=12.0).astype(float), r.render(time=0.0).astype(float)
    steps = [np.abs(b - a)[..., :3].mean() for a, b in zip(frames, frames[1:], strict=False)]
    assert max(steps) < 2.5 * np.median(steps) + 1.5, steps
    assert noon[..., :3].mean() > 2.5 * midnight[..., :3].mean()
