"""The cloudscape from any height: the aperiodic lookup (no period in any direction), the
formations, the painted weather map and the formations' shadows (glsl/include/sea.glsl,
glsl/include/tiles.glsl)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from support import assert_one_line_error, cli


def _capture(tmp_path, *sets):
    out = tmp_path / "out.png"
    args = ["capture", "--width", "64", "--height", "36", "-o", out]
    for s in sets:
        args += ["--set", s]
    return cli(*args), out


@pytest.mark.parametrize(
    "case",
    ["missing", "directory", "not-an-image", "one-texel", "two-channels", "nan"],
)
def test_a_bad_weather_map_is_one_line(tmp_path, case):
    """Every bad map gets one line and exit 2, and no picture."""
    p = tmp_path / "map.png"
    if case == "missing":
        p = tmp_path / "nowhere.png"
    elif case == "directory":
        p = tmp_path / "folder"
        p.mkdir()
    elif case == "not-an-image":
        p.write_bytes(b"not a png at all")
    elif case == "one-texel":
        Image.fromarray(np.zeros((1, 1), np.uint8)).save(p)
    elif case == "two-channels":
        Image.fromarray(np.zeros((8, 8, 2), np.uint8), "LA").save(p)
    elif case == "nan":
        p = tmp_path / "map.tif"
        a = np.ones((8, 8), np.float32)
        a[3, 3] = np.nan
        Image.fromarray(a, "F").save(p)
    proc, out = _capture(tmp_path, f"clouds.weather_map={p}")
    assert_one_line_error(proc, 2, contains=("weather_map",))
    assert not out.exists()
