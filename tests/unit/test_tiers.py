"""The tiers are folders: each test's marker is its folder's, a test outside them is refused, and
the unit tier refuses a device and a subprocess (tests/unit/conftest.py)."""

from __future__ import annotations

import os
import subprocess

import pytest
from support import ROOT, TIERS, tier_of


def test_a_test_is_of_its_folders_tier_and_none_lives_outside_them(request):
    assert tier_of(ROOT / "tests" / "gpu" / "test_render.py") == "gpu"
    assert tier_of(ROOT / "tests" / "soak" / "sub" / "test_x.py") == "soak"
    for stray in (ROOT / "tests" / "test_render.py", ROOT / "tests" / "support" / "test_x.py"):
        with pytest.raises(pytest.UsageError, match=r"must live in one of tests/\{unit,gpu,cli,soak\}/"):
            tier_of(stray)
    assert [m.name for m in request.node.iter_markers() if m.name in TIERS] == ["unit"]
    assert sorted(p.name for p in (ROOT / "tests").iterdir() if p.is_dir() and (p / "conftest.py").exists()) == sorted(TIERS)
    assert not list((ROOT / "tests").glob("test_*.py"))


def test_the_unit_tier_refuses_a_subprocess_and_a_device():
    from vkclouds.gpu import Context

    with pytest.raises(AssertionError, match=r"started a subprocess: it belongs in tests/cli/"):
        subprocess.run(["true"], check=False)
    with pytest.raises(AssertionError, match=r"started a subprocess"):
        os.system("true")
    with pytest.raises(AssertionError, match=r"opened a Vulkan context: it belongs in tests/gpu/"):
        Context()
