"""Test fixtures: one GPU context for the session with strict validation; a test that makes
the validation layer say anything (warning or error) fails.

Tiers (markers, pyproject.toml): every test is marked from what it does, read from its source,
its fixtures' and the helpers of its module it calls: ``gpu`` (a Vulkan device), ``cli`` (the
command in a subprocess), ``soak`` (thousands of frames: marked by hand), or else ``unit``, which
must need no device (a unit test that opens a Vulkan context fails) and runs in under 30 s on
two cores: ``pytest -m unit`` (Hypothesis takes a tenth of its examples unless VKCLOUDS_FUZZ=full,
which CI sets: tests/test_fuzz.py). README's test command runs them all.
"""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp(prefix="vkclouds-xdg-"))
os.environ["VKCLOUDS_VALIDATION"] = "1"  # subprocesses too: the CLI exits 3 on any message


GPU_HINTS = ("Context(", "Renderer(", "vkclouds.render(", "vkclouds.noise(", "Scene.open(", "Viewer(", "generate(")
CLI_HINTS = ("run_cli(", "run_without(", "cli.main(", "main([", "subprocess.")


def _sources(item) -> str:
    """The test's source, its fixtures' and that of every function of its module it reaches."""
    module = item.module
    seen, todo, out = set(), [getattr(item, "function", None)], []
    for defs in item._fixtureinfo.name2fixturedefs.values():
        todo += [d.func for d in defs]
    while todo:
        fn = todo.pop()
        fn = getattr(fn, "__wrapped__", fn)
        if fn is None or id(fn) in seen or not inspect.isfunction(fn):
            continue
        seen.add(id(fn))
        try:
            out.append(inspect.getsource(fn))
        except (OSError, TypeError):
            continue
        if fn.__module__ == module.__name__:
            todo += [getattr(module, n, None) for n in fn.__code__.co_names]
    return "\n".join(out)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("soak"):
            item.add_marker(pytest.mark.gpu)
            continue
        src = _sources(item)
        tiers = [t for t in ("gpu", "cli") if item.get_closest_marker(t)]  # marked by hand
        if "gpu" not in tiers and ("ctx" in item.fixturenames or any(h in src for h in GPU_HINTS)):
            tiers.append("gpu")
        if "cli" not in tiers and any(h in src for h in CLI_HINTS):
            tiers.append("cli")
        for tier in tiers or ["unit"]:
            if not item.get_closest_marker(tier):
                item.add_marker(getattr(pytest.mark, tier))


@pytest.fixture(autouse=True)
def unit_needs_no_device(request, monkeypatch):
    """A ``unit`` test that opens a Vulkan context is in the wrong tier."""
    if request.node.get_closest_marker("unit"):
        from vkclouds.gpu import context

        def refuse(*args, **kwargs):
            raise AssertionError("a unit test opened a Vulkan context: its tier is gpu (tests/conftest.py)")

        monkeypatch.setattr(context.Context, "__init__", refuse)
    yield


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
