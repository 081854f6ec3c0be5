"""Presets written back (vkclouds/presets: preset_text, what `view --save-preset` writes): the
TOML reads back through load_preset to the very same config."""

from __future__ import annotations

from vkclouds.presets import load_preset, preset_text


def test_bookmarks_round_trip_and_capture_renders_one(tmp_path):
    """[[bookmarks]] survive preset_text; `capture --bookmark` is the same picture as the
    bookmark's camera and time given as flags; an unknown or a repeated name is one line."""
    from support import assert_one_line_error, cli

    from vkclouds.config import Bookmark, Config

    cfg = Config(bookmarks=(Bookmark("high", (1.0, 80.0, 2.0), 10.0, -35.0, 2.5), Bookmark("low", (0.0, 3.0, 0.0), 30.0, 0.0, 0.0))).validate()
    path = tmp_path / "marks.toml"
    path.write_text(preset_text(cfg))
    assert load_preset(str(path)).bookmarks == cfg.bookmarks
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    size = ("--width", "96", "--height", "54", "--msaa", "1")
    assert cli("capture", "--preset", path, "--bookmark", "high", *size, "-o", a).returncode == 0
    flags = ("--camera", "1,80,2", "--yaw", "10", "--pitch", "-35", "--time", "2.5")
    assert cli("capture", "--preset", path, *flags, *size, "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    assert_one_line_error(cli("capture", "--preset", path, "--bookmark", "none", *size, "-o", a), 2, contains=("'none'", "high, low"))
    twice = tmp_path / "twice.toml"
    twice.write_text('[[bookmarks]]\nname = "x"\n[[bookmarks]]\nname = "x"\n')
    assert_one_line_error(cli("capture", "--preset", twice, *size, "-o", a), 2, contains=("bookmarks[1].name",))
