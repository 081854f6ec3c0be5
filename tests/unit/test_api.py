"""The Python API (vkclouds/api.py): the same pixels and texels as the CLI, many frames on one
context, presets and parameters to inspect, and the CLI's error classes."""

from __future__ import annotations

import pytest
from support import ROOT

import vkclouds


def test_the_package_shows_its_api_and_errors():
    """dir(vkclouds) lists the API and the error family (help() and completion see them), and
    the package says it is typed (py.typed) and carries its licence."""
    from pathlib import Path

    shown = dir(vkclouds)
    for name in (
        "render",
        "noise",
        "Renderer",
        "load_preset",
        "list_presets",
        "params",
        "VkcloudsError",
        "ConfigError",
        "RendererClosed",
        "NoVulkanDriver",
        "OutputError",
    ):
        assert name in shown, name
        assert getattr(vkclouds, name) is not None
    assert issubclass(vkclouds.RendererClosed, vkclouds.VkcloudsError)
    assert (Path(vkclouds.__file__).parent / "py.typed").exists()
    root = ROOT
    assert "MIT License" in (root / "LICENSE").read_text()


def test_the_api_and_a_capture_request_check_a_skybox_size_in_one_place():
    """`vkclouds.skybox` and `capture --panorama` refuse a size that cannot be written with the
    one check (api.skybox_face), each naming its own argument, before any GPU work."""
    from dataclasses import replace

    from vkclouds.api import skybox_face
    from vkclouds.config import Config
    from vkclouds.errors import ConfigError
    from vkclouds.jobs import CaptureRequest

    with pytest.raises(ConfigError, match=r"^a panorama is size x size/2: size must be at least 2, got 1$"):
        vkclouds.skybox("panorama", size=1)
    with pytest.raises(ConfigError, match=r"^size must be at least 1, got 0$"):
        vkclouds.skybox("cube", size=0)
    cfg = Config()
    narrow = replace(cfg, render=replace(cfg.render, width=1))
    with pytest.raises(ConfigError, match=r"^a panorama is --width x --width/2: --width must be at least 2, got 1$"):
        CaptureRequest(narrow, "p.png", panorama=True).validate()
    assert CaptureRequest(narrow, "c_{face}.png", cubemap=True).validate()
    assert [skybox_face("panorama", n) for n in (2, 64, 2048)] == [16, 16, 512]
    assert skybox_face("cube", 96) == 96
