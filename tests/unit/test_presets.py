"""Presets written back (vkclouds/presets: preset_text, what `view --save-preset` writes): the
TOML reads back through load_preset to the very same config."""

from __future__ import annotations

from dataclasses import replace

import pytest

from vkclouds.config import DayKey, resolve
from vkclouds.presets import load_preset, preset_text


@pytest.mark.parametrize("name", ["default", "sunset", "clearings", "night"])
def test_preset_text_round_trips(tmp_path, name):
    """Every non-default parameter, the camera, the objects and the day keys."""
    cfg = resolve(load_preset(name), overrides=[("clouds.displacement", "9", True), ("camera.look_at", "none", True)])
    cfg = replace(cfg, day=(DayKey(3.0), DayKey(15.0, ambient=0.7)))
    path = tmp_path / "p.toml"
    path.write_text(preset_text(cfg, "saved"))
    assert load_preset(str(path)) == cfg
    plain = preset_text(load_preset("default"))  # the defaults write nothing but the camera, what the preset sets, its objects
    assert "[camera]" in plain and "[clouds]" not in plain and "[light]" not in plain and "[[day]]" not in plain
