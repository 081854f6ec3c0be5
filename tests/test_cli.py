"""The command line: version, help on every subcommand, one-line errors."""

from __future__ import annotations

import pytest
from conftest import assert_one_line_error, run_cli

from vkclouds import __version__
from vkclouds.cli import build_parser


def test_version():
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"vkclouds {__version__}"


def _subcommands():
    ap = build_parser()
    out = []
    for action in ap._subparsers._group_actions:
        for name, sub in action.choices.items():
            out.append([name])
            if sub._subparsers:
                for a2 in sub._subparsers._group_actions:
                    out += [[name, n2] for n2 in a2.choices]
    return out


@pytest.mark.parametrize("cmd", _subcommands(), ids=lambda c: " ".join(c))
def test_help_on_every_subcommand(cmd):
    proc = run_cli(*cmd, "--help")
    assert proc.returncode == 0 and "usage: vkclouds " + " ".join(cmd) in proc.stdout


def test_verbose_logs_the_device_choice(tmp_path):
    proc = run_cli("-v", "noise", "-o", tmp_path / "n.npy", "--size", "8", "--cells", "2", "--supersample", "1")
    assert proc.returncode == 0, proc.stderr
    assert "vkclouds: DEBUG: device [0] " in proc.stderr and "<- chosen" in proc.stderr


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--size", "3"], ["--size", "from 4 to 65536"]),
        (["--cells", "x,8"], ["--cells", "comma-separated"]),
        (["--cells", "0"], ["noise.cells", "from 1 to size/2"]),
        (["--supersample", "9"], ["--supersample", "1 to 8"]),
        (["--cells", "4,8", "--format", "r8"], ["noise.format r8 holds 1 channel"]),
        (["--seed", "-1"], ["--seed", "from 0 to 18446744073709551615"]),
        (["--size", "nan"], ["--size", "an integer is needed"]),
        (["--size", "64", "--cells", "40"], ["noise.cells", "from 1 to size/2"]),
    ],
)
def test_bad_noise_parameters_one_line(tmp_path, args, contains):
    out = tmp_path / "n.npy"
    assert_one_line_error(run_cli("noise", "-o", out, *args), 2, contains)
    assert not out.exists()


def test_unwritable_output_is_refused(tmp_path):
    assert_one_line_error(run_cli("noise", "-o", tmp_path / "no" / "such" / "n.npy", "--size", "8", "--cells", "2"), 2, ["does not exist"])
    assert_one_line_error(run_cli("noise", "-o", tmp_path, "--size", "8", "--cells", "2"), 2, ["is a directory"])
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        import os

        target = ro / "n.npy" if not os.access(ro, os.W_OK) else "/proc/vkclouds-test.npy"  # root ignores mode bits
        proc = run_cli("noise", "-o", target, "--size", "8", "--cells", "2")
        assert_one_line_error(proc, 2, ["cannot write", str(target)])
        assert not os.path.exists(target)
    finally:
        ro.chmod(0o755)


def test_every_subpackage_and_data_file_is_packaged():
    """pyproject lists packages explicitly: a new subpackage or data folder must be added there."""
    import tomllib

    from conftest import ROOT

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vkclouds").rglob("__init__.py")}
    assert found <= listed, found - listed
    assert cfg["package-dir"]["vkclouds._spirv"] == "spirv"
    assert "*.toml" in cfg["package-data"]["vkclouds.presets"] and "*.spv" in cfg["package-data"]["vkclouds._spirv"]
