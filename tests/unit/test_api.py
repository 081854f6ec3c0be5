"""The Python API (vkclouds/api.py): the same pixels and texels as the CLI, many frames on one
context, presets and parameters to inspect, and the CLI's error classes."""

from __future__ import annotations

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
