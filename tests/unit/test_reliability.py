"""Bad input, faults and load: every case is one `vkclouds: error:` line, a non-zero exit and
nothing written (no target, no temp file); nothing corrupt is reported as success."""

from __future__ import annotations


def test_join_negative_values_only_touches_option_values():
    from vkclouds.cli import build_parser, join_negative_values

    p = build_parser()
    assert join_negative_values(p, ["capture", "-o", "x.png", "--camera", "-1,2,3", "--pitch", "-35", "--set", "clouds.height=-3"]) == [
        "capture",
        "-o",
        "x.png",
        "--camera=-1,2,3",
        "--pitch=-35",
        "--set",
        "clouds.height=-3",
    ]
    assert join_negative_values(p, ["capture", "--paused", "-v"]) == ["capture", "--paused", "-v"]
