"""What the tests of every tier share: the repository's root, each tier's marker, the CLI in
process (``cli``) or in a subprocess (``run_cli``) and its one-line errors, a small disk to fill,
and the lavapipe-only guard."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TESTS = ROOT / "tests"
TIERS = ("unit", "gpu", "cli", "soak")


def tier_of(path: Path) -> str:
    """The tier of the test file at ``path``: the tier folder it lies in under tests/. A test
    anywhere else has none, and is refused rather than run unmarked."""
    parts = Path(path).resolve().relative_to(TESTS).parts
    if len(parts) < 2 or parts[0] not in TIERS:
        raise pytest.UsageError(f"{path}: a test must live in one of tests/{{{','.join(TIERS)}}}/ (its tier)")
    return parts[0]


def mark_folder(items, folder: Path, *marks) -> None:
    """Give every test under ``folder`` the ``marks``: how each tier's conftest.py sets its own."""
    for item in items:
        if folder in Path(item.path).parents:
            for mark in marks:
                item.add_marker(mark)


def cli(*args, env=None, cwd=None) -> subprocess.CompletedProcess:
    """Run the vkclouds command in this process (``cli.main``), its standard streams captured;
    returns what ``run_cli`` returns. For every CLI test that does not test the process boundary
    itself (signals, the interpreter's start, a driver missing from the environment)."""
    from vkclouds import cli as command

    streams = [io.TextIOWrapper(io.BytesIO(), encoding="utf-8", write_through=True) for _ in range(2)]
    saved = {k: os.environ.get(k) for k in env or {}}
    here, argv = os.getcwd(), sys.argv
    try:
        sys.argv = ["vkclouds", *map(str, args)]  # what `bench` records as its command
        os.environ.update({k: str(v) for k, v in (env or {}).items()})
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(streams[0]), contextlib.redirect_stderr(streams[1]):
            try:
                status = command.main([str(a) for a in args])
            except SystemExit as exc:  # argparse's --help and --version
                status = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    finally:
        os.chdir(here)
        sys.argv = argv
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    out, err = (s.buffer.getvalue().decode("utf-8", "replace") for s in streams)
    return subprocess.CompletedProcess(["vkclouds", *map(str, args)], status, out, err)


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


def lavapipe_only(ctx) -> None:
    """Skip an expectation that holds on lavapipe alone (its device name, the goldens), unless
    VKCLOUDS_LAVAPIPE_TESTS=1 asks for it anyway."""
    if "llvmpipe" not in ctx.device_name and not os.environ.get("VKCLOUDS_LAVAPIPE_TESTS"):
        pytest.skip(f"lavapipe-only expectation; the device is {ctx.device_name} (VKCLOUDS_LAVAPIPE_TESTS=1 runs it)")


def small_tmpfs(tmp_path, size: str):
    """A tmpfs of ``size`` (like "200k") under ``tmp_path``, unmounted when the test ends: a disk
    to fill (root only; the test is skipped where it cannot be mounted)."""
    mnt = tmp_path / f"disk-{size}"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("needs root and tmpfs to fill a disk")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)
