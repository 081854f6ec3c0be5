"""The Python API (vkclouds/api.py): the same pixels and texels as the CLI, many frames on one
context, presets and parameters to inspect, and the CLI's error classes."""

from __future__ import annotations

import numpy as np
import pytest

import vkclouds
from vkclouds.errors import ConfigError


def test_many_frames_on_one_renderer():
    from vkclouds.gpu import live_objects

    before = live_objects()
    with vkclouds.Renderer(width=64, height=36, msaa=1) as r:
        assert r.device
        a, b = r.render(time=0.0), r.render(time=3.0)
        moved = r.render(time=0.0, camera=(5.0, 20.0, 0.0), yaw=30.0, pitch=-20.0)
        assert np.array_equal(a, r.render(time=0.0))  # deterministic
        assert np.abs(a.astype(int) - b.astype(int)).mean() > 0.5 and np.abs(a.astype(int) - moved.astype(int)).mean() > 5
        with pytest.raises(ConfigError, match="fixed per Renderer"):
            r.render(overrides={"clouds.radius": 30.0})
        with pytest.raises(ConfigError, match="clouds.ring_cell"):
            r.render(overrides={"clouds.ring_cell": 2})
    assert np.array_equal(a, vkclouds.render(width=64, height=36, msaa=1, time=0.0))
    assert live_objects() == before


def test_presets_params_and_errors():
    assert list(vkclouds.list_presets()) == ["default", "sunset", "overcast", "clearings", "dawn", "dusk", "night", "islands"]
    cfg = vkclouds.load_preset("sunset")
    assert cfg.light.sun_elevation < vkclouds.load_preset("default").light.sun_elevation
    keys = [p["key"] for p in vkclouds.params()]
    assert "clouds.displacement" in keys and "noise.format" in keys
    with pytest.raises(ConfigError, match="did you mean clouds.displacement"):
        vkclouds.render(width=16, height=9, overrides={"clouds.displacment": 3})
    with pytest.raises(ConfigError, match="light.sun_intensity must be a finite number"):
        vkclouds.render(width=16, height=9, overrides={"light.sun_intensity": float("nan")})
    with pytest.raises(ConfigError, match="noise.size"):
        vkclouds.noise(size=3)
    with pytest.raises(AttributeError):
        vkclouds.nonesuch  # noqa: B018


def test_the_readme_example_runs():
    from support import ROOT

    text = (ROOT / "README.md").read_text()
    block = text.split("### From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["img"].shape == (180, 320, 4) and len(scope["frames"]) == 4 and scope["vol"].shape == (32, 32, 32, 2)
    assert scope["cfg"].fog.end > 0


def test_a_config_is_validated_once(monkeypatch):
    """The API resolves a config through the CLI's boundary (config.resolve) and passes the
    validated config down: Renderer, Scene and the frame check only the device's limit again."""
    import vkclouds.config as config

    calls = []
    real = config.check_dataclass

    def counting(path, obj):
        calls.append((path, id(obj)))
        return real(path, obj)

    monkeypatch.setattr(config, "check_dataclass", counting)
    img = vkclouds.render(width=32, height=18, msaa=1, time=1.0, overrides={"clouds.displacement": 9.0})
    assert img.shape == (18, 32, 4)
    assert len(calls) == len(set(calls)), f"a section was checked again: {calls}"
    # clouds: the preset's when it loads, then the one the override made, and never again
    assert [p for p, _ in calls].count("clouds") == 2 and [p for p, _ in calls].count("light") == 1
    with pytest.raises(ConfigError, match="render.width must be an integer from 1 to"):  # the device's limit still holds
        config.resolve(config.Config(), width=999999).validate(4096)
