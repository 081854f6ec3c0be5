"""The command line: version, help on every subcommand, one-line errors."""

from __future__ import annotations

import pytest

from vkclouds.cli import build_parser


def test_scene_flags_come_from_the_schema():
    """capture's and view's scene flags: no default of their own (None: the preset's value holds),
    the schema's ranges and choices, the parameter they set named in their help."""
    from vkclouds.cli import SCENE_FLAGS
    from vkclouds.config import spec_of
    from vkclouds.errors import UsageError

    parser = build_parser()
    for command in (["capture", "-o", "x.png"], ["view"]):
        args = parser.parse_args(command)
        for flag in SCENE_FLAGS:
            assert getattr(args, flag.lstrip("-").replace("-", "_")) is None, flag
    for flag, key in SCENE_FLAGS.items():
        spec = spec_of(key)
        action = next(a for a in parser._subparsers._group_actions[0].choices["capture"]._actions if flag in a.option_strings)
        assert key in action.help and spec.doc.split(";")[0] in action.help
        if spec.choices:
            assert action.choices == list(spec.choices)
        elif spec.kind in ("int", "float"):
            too_big = str(int(spec.hi) + 1 if spec.kind == "int" else spec.hi * 1.01 + 1)
            with pytest.raises(UsageError, match=f"{flag}: .*must be"):
                parser.parse_args(["capture", "-o", "x.png", flag, too_big])


def test_presets_yaw_and_pitch_without_look_at_are_the_camera(tmp_path):
    """A preset's camera with yaw and pitch and no look_at turns the camera so (before, the
    default look_at won and they were silently ignored); with a look_at too, the look_at wins, as
    in presets that `view --save-preset` writes."""
    from vkclouds.presets import load_preset, preset_text

    (tmp_path / "turned.toml").write_text("[camera]\nyaw = 90.0\npitch = -5.0\n")
    cam = load_preset(str(tmp_path / "turned.toml")).camera
    assert cam.look_at is None and (cam.yaw, cam.pitch) == (90.0, -5.0)
    (tmp_path / "saved.toml").write_text(preset_text(load_preset("default")))
    assert load_preset(str(tmp_path / "saved.toml")).camera == load_preset("default").camera
