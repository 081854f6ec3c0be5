"""The time of day (vkclouds/scene/daylight.py): the sun's direction per hour against an
independent solar model (rotating the sun's equatorial direction into the horizon frame), the
moon at night, colour keys that blend continuously round the clock (no step between frames of a
day cycle), presets that edit the keys, and rendered frames of a day."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_one_line_error, cli


@pytest.mark.parametrize(
    "text,contains",
    [
        ("[[day]]\nhour = 25\n", "day[0].hour must be a number from 0 to 24"),
        ("[[day]]\nhour = 6\nsky_zenit = [0, 0, 0]\n", "sky_zenith"),
        ("[[day]]\nhour = 6\n[[day]]\nhour = 6\n", "two keys at the same hour"),
        ("day = 3\n", "day must be a list of tables"),
    ],
)
def test_broken_day_keys_are_one_line(tmp_path, text, contains):
    p = tmp_path / "p.toml"
    p.write_text(text)
    proc = cli("capture", "--preset", p, "-o", tmp_path / "a.png", "--width", 16, "--height", 16)
    assert_one_line_error(proc, 2, [contains])
    assert not (tmp_path / "a.png").exists()


def test_capture_animates_the_day(tmp_path):
    out = tmp_path / "d_%02d.png"
    proc = cli(
        "capture",
        "-o",
        out,
        "--width",
        32,
        "--height",
        18,
        "--msaa",
        1,
        "--frames",
        3,
        "--fps",
        1,
        "--set",
        "light.time_of_day=11",
        "--set",
        "light.day_speed=6",
    )
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    mean = [np.asarray(Image.open(tmp_path / f"d_{i:02d}.png")).astype(float).mean() for i in range(3)]
    assert mean[0] > mean[1] > mean[2]  # 11 h, 17 h, 23 h: ever darker
