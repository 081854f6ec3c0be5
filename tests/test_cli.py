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


def test_scene_flags_come_from_the_schema():
    """capture's and view's scene flags: no default of their own (None: the preset's value holds),
    the schema's ranges and choices, the parameter they set named in their help."""
    from vkclouds.cli import SCENE_FLAGS, build_parser
    from vkclouds.config import spec_of
    from vkclouds.errors import UsageError

    parser = build_parser()
    for command in (["capture", "-o", "x.png"], ["view"]):
        args = parser.parse_args(command)
        for flag in SCENE_FLAGS:
            assert getattr(args, flag.lstrip("-").replace("-", "_")) is None, flag
    for flag, key in SCENE_FLAGS.items():
        spec = spec_of(key)
        action = next(a for a in parser._subparsers._group_actions[0].choices["capture"]._actions if flag in a.option_strings)
        assert key in action.help and spec.doc.split(";")[0] in action.help
        if spec.choices:
            assert action.choices == list(spec.choices)
        elif spec.kind in ("int", "float"):
            too_big = str(int(spec.hi) + 1 if spec.kind == "int" else spec.hi * 1.01 + 1)
            with pytest.raises(UsageError, match=f"{flag}: .*must be"):
                parser.parse_args(["capture", "-o", "x.png", flag, too_big])


def test_the_signal_policy_is_the_cli_s(monkeypatch):
    """gpu/ wraps a submission in whatever guard its client installs (none by default); the CLI
    installs the jobs' one, under which a SIGINT raised mid-submission lands once it is made."""
    import os
    import signal

    from vkclouds import cli, jobs
    from vkclouds.gpu import commands

    monkeypatch.setattr(commands, "_submit_guard", commands._submit_guard)
    commands.guard_submissions(None)
    assert commands._submit_guard is not jobs.signals_held
    assert cli.main(["presets"]) == 0
    assert commands._submit_guard is jobs.signals_held
    order = []
    with pytest.raises(KeyboardInterrupt):
        with jobs.signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            order.append("the submission went on")
    assert order == ["the submission went on"]
