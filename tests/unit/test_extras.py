"""The optional dependencies (vkclouds/extras.py, pyproject.toml's extras): the base install runs
without them, and a command that needs a missing one fails in one line naming the extra, before
any GPU work and without writing a file."""

from __future__ import annotations

import sys
import tomllib

import pytest
from support import ROOT

from vkclouds.errors import ExtraMissing
from vkclouds.extras import EXTRAS, need


def test_need_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "glfw", None)
    with pytest.raises(ExtraMissing) as e:
        need("glfw", "the viewer")
    assert str(e.value) == "the viewer needs glfw, which is not installed: pip install 'vkclouds[viewer]'"
    assert need("sarif_om", "x").__name__ == "sarif_om"  # installed here: the module itself


def test_the_extras_match_pyproject():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    base = " ".join(meta["dependencies"]).lower()
    extras = meta["optional-dependencies"]
    for dist, extra in EXTRAS.values():
        assert dist not in base, f"{dist} is in the base install"
        assert any(req.startswith(dist) for req in extras[extra]), (dist, extra)
    assert extras["all"] == ["vkclouds[viewer,video,sarif,compress,ocio,toolchain,bake,ui,slang]"]
