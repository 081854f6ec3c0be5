"""Test fixtures: one GPU context for the session with strict validation; a test that makes
the validation layer say anything (warning or error) fails."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp(prefix="vkclouds-xdg-"))
os.environ["VKCLOUDS_VALIDATION"] = "1"  # subprocesses too: the CLI exits 3 on any message


@pytest.fixture(scope="session")
def ctx():
    from vkclouds.gpu import Context

    c = Context(validation=True)
    assert c.validation
    yield c
    c.close(check=False)


def lavapipe_only(ctx) -> None:
    """Skip an expectation that holds on lavapipe alone (its device name, the goldens), unless
    VKCLOUDS_LAVAPIPE_TESTS=1 asks for it anyway."""
    if "llvmpipe" not in ctx.device_name and not os.environ.get("VKCLOUDS_LAVAPIPE_TESTS"):
        pytest.skip(f"lavapipe-only expectation; the device is {ctx.device_name} (VKCLOUDS_LAVAPIPE_TESTS=1 runs it)")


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


def run_cli(*args, env=None, cwd=None):
    """Run `python -m vkclouds ARGS` in a subprocess; returns CompletedProcess (text)."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "vkclouds", *map(str, args)], capture_output=True, text=True, env=full_env, cwd=cwd)


def assert_one_line_error(proc, status=2, contains=()):
    assert proc.returncode == status, (proc.returncode, proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith("vkclouds: error: "), lines[0]
    for c in contains:
        assert c in lines[0], (c, lines[0])
    return lines[0]


def small_tmpfs(tmp_path, size: str):
    """A tmpfs of ``size`` (like "200k") under ``tmp_path``, unmounted when the test ends: a disk
    to fill (root only; the test is skipped where it cannot be mounted)."""
    mnt = tmp_path / f"disk-{size}"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("needs root and tmpfs to fill a disk")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)
