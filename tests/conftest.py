"""Fixtures of every tier: one GPU context for the session with strict validation (a test that
makes the validation layer say anything, warning or error, fails) and a private cache.

Tiers are folders, and each folder's conftest.py sets its marker (pyproject.toml lists them):
``unit/`` (no device, no subprocess: its conftest refuses both; under 30 s on two cores with
``pytest -m unit``), ``gpu/`` (renders or computes on a Vulkan device), ``cli/`` (the vkclouds
command, in process through ``cli.main`` or in a subprocess where the process boundary is what is
tested) and ``soak/`` (thousands of frames, also marked ``gpu``). Hypothesis takes a tenth of its
examples unless VKCLOUDS_FUZZ=full, which CI sets (tests/support/fuzz.py). README's test command
runs them all. Helpers the tiers share are in tests/support/.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from support import tier_of

os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp(prefix="vkclouds-xdg-"))
os.environ["VKCLOUDS_VALIDATION"] = "1"  # subprocesses too: the CLI exits 3 on any message


def pytest_collection_modifyitems(config, items):
    """A test outside the tier folders has no tier: refuse it rather than run it unmarked."""
    for item in items:
        tier_of(Path(item.path))  # raises for a test outside the tier folders


@pytest.fixture(scope="session")
def ctx():
    from vkclouds.gpu import Context

    c = Context(validation=True)
    assert c.validation
    yield c
    c.close(check=False)


@pytest.fixture(autouse=True)
def strict_validation(request):
    """Fail the test if the session context logged validation messages during it."""
    if "ctx" not in request.fixturenames:
        yield
        return
    c = request.getfixturevalue("ctx")
    before = len(c.validation_messages)
    yield
    new = c.validation_messages[before:]
    del c.validation_messages[before:]
    if new:
        pytest.fail("validation layer: " + " | ".join(f"{lvl}: {msg}" for lvl, msg in new[:3]), pytrace=False)


@pytest.fixture(autouse=True)
def isolated_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VKCLOUDS_CACHE_DIR", str(tmp_path / "cache"))
