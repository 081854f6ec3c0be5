"""The unit tier: every test in this folder is marked ``unit``, and may open neither a Vulkan
device nor a subprocess (either fails the test, naming the tier it belongs to)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from support import mark_folder


def pytest_collection_modifyitems(items):
    mark_folder(items, Path(__file__).parent, pytest.mark.unit)


def _refuse(what: str, tier: str):
    def refuse(*args, **kwargs):
        raise AssertionError(f"a unit test {what}: it belongs in tests/{tier}/ (tests/unit/conftest.py)")

    return refuse


@pytest.fixture(autouse=True)
def no_device_no_subprocess(monkeypatch):
    from vkclouds.gpu import context

    monkeypatch.setattr(context.Context, "__init__", _refuse("opened a Vulkan context", "gpu"))
    monkeypatch.setattr(subprocess.Popen, "__init__", _refuse("started a subprocess", "cli"))
    for name in ("system", "fork", "forkpty", "posix_spawn", "posix_spawnp", "execv", "execve"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, _refuse("started a subprocess", "cli"))
    yield
