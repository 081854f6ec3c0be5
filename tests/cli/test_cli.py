"""The command line: version, help on every subcommand, one-line errors."""

from __future__ import annotations

import pytest
from support import assert_one_line_error, cli

from vkclouds import __version__
from vkclouds.cli import build_parser


def test_version():
    proc = cli("--version")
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
    proc = cli(*cmd, "--help")
    assert proc.returncode == 0 and "usage: vkclouds " + " ".join(cmd) in proc.stdout


def test_verbose_logs_the_device_choice(tmp_path):
    proc = cli("-v", "noise", "-o", tmp_path / "n.npy", "--size", "8", "--cells", "2", "--supersample", "1")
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
    assert_one_line_error(cli("noise", "-o", out, *args), 2, contains)
    assert not out.exists()


def test_unwritable_output_is_refused(tmp_path):
    assert_one_line_error(cli("noise", "-o", tmp_path / "no" / "such" / "n.npy", "--size", "8", "--cells", "2"), 2, ["does not exist"])
    assert_one_line_error(cli("noise", "-o", tmp_path, "--size", "8", "--cells", "2"), 2, ["is a directory"])
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        import os

        target = ro / "n.npy" if not os.access(ro, os.W_OK) else "/proc/vkclouds-test.npy"  # root ignores mode bits
        proc = cli("noise", "-o", target, "--size", "8", "--cells", "2")
        assert_one_line_error(proc, 2, ["cannot write", str(target)])
        assert not os.path.exists(target)
    finally:
        ro.chmod(0o755)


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


def test_view_refuses_a_preset_path_that_is_not_toml_or_is_the_screenshot(tmp_path):
    """--save-preset a.png --screenshot a.png would write the preset over the picture: refused
    before any window opens, as is a preset name that is not .toml."""
    proc = cli("view", "--save-preset", tmp_path / "a.png", "--screenshot", tmp_path / "a.png", "--frames", "1")
    assert_one_line_error(proc, 2, ["--save-preset writes a TOML preset", "a.png"])
    proc = cli("view", "--save-preset", tmp_path / "state.json", "--frames", "1")
    assert_one_line_error(proc, 2, ["ending in .toml"])
    assert not list(tmp_path.iterdir())


def test_outputs_through_a_link_keep_their_container(tmp_path):
    """An output that is a symlink is written through (as documented), but not over a file of
    another container: a .glb linked to a .png is refused, and the .png keeps its bytes."""
    (tmp_path / "pic.png").write_bytes(b"a picture")
    (tmp_path / "mesh.glb").symlink_to(tmp_path / "pic.png")
    proc = cli("bake-mesh", "puff", "-o", tmp_path / "mesh.glb")
    assert_one_line_error(proc, 2, ["mesh.glb", "links to", "pic.png", ".glb data would replace that .png"])
    (tmp_path / "still.jpg").symlink_to(tmp_path / "pic.png")
    proc = cli("capture", "-o", tmp_path / "still.jpg", "--width", "16", "--height", "16")
    assert_one_line_error(proc, 2, ["still.jpg", "links to"])
    assert (tmp_path / "pic.png").read_bytes() == b"a picture"


def test_set_values_are_echoed_short_and_escaped(tmp_path):
    """A --set value of 100,000 characters is cut in the error line; a NUL in a mesh path is
    escaped (it was echoed raw)."""
    proc = cli("capture", "-o", tmp_path / "x.png", "--set", "light.sun_color=" + "x" * 100_000)
    line = assert_one_line_error(proc, 2, ["light.sun_color", "characters left out"])
    assert len(line) < 700
    (tmp_path / "nul.toml").write_text('[[objects]]\nkind = "mesh"\npath = "a\\u0000b.obj"\n')
    proc = cli("capture", "-o", tmp_path / "x.png", "--preset", tmp_path / "nul.toml")
    assert "\0" not in proc.stderr
    assert_one_line_error(proc, 2, ["a\\x00b.obj"])


def test_presets_nested_thousands_deep_are_one_line(tmp_path):
    (tmp_path / "deep.toml").write_text("[light]\nsun_color = " + "[" * 5000 + "1" + "]" * 5000 + "\n")
    proc = cli("capture", "-o", tmp_path / "x.png", "--preset", tmp_path / "deep.toml")
    assert_one_line_error(proc, 2, ["deep.toml", "nested too deeply"])


@pytest.mark.parametrize("value", ["-0.5", "-0.001"])
def test_time_of_day_is_off_or_an_hour(tmp_path, value):
    """-1 is off and 0.. an hour; a value between is neither (it was taken as off)."""
    proc = cli("capture", "-o", tmp_path / "x.png", "--set", f"light.time_of_day={value}")
    assert_one_line_error(proc, 2, ["light.time_of_day must be -1 (off) or an hour from 0", value])


@pytest.mark.parametrize(
    "args, hint",
    [
        (["--panorama", "--compress", "zstd"], "written uncompressed"),
        (["--mips"], "one image of one level"),
        (["--hdr"], ".exr or .hdr"),
    ],
)
def test_skybox_flags_outside_cube_maps_give_their_own_hint(tmp_path, args, hint):
    """--compress on a panorama or --mips on a still: the hint is about cube maps and that
    flag, not the --hdr hint they all showed."""
    proc = cli("capture", "-o", tmp_path / "p.png", "--width", "64", *args)
    line = assert_one_line_error(proc, 2, [f"{args[-1] if args[-1].startswith('--') else args[-2]} applies to cube maps", hint])
    if args[-1] != "--hdr":
        assert ".exr or .hdr" not in line


def test_presets_ocio_config_is_beside_the_preset(tmp_path, monkeypatch):
    """A preset's relative render.ocio_config is read beside the preset (as mesh paths are),
    not from the working folder; --ocio-config naming a folder says it is a folder."""
    from vkclouds.presets import load_preset

    (tmp_path / "looks").mkdir()
    (tmp_path / "looks" / "scene.toml").write_text('[render]\nocio_config = "studio/config.ocio"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert load_preset(str(tmp_path / "looks" / "scene.toml")).render.ocio_config == str(tmp_path / "looks" / "studio" / "config.ocio")
    pytest.importorskip("PyOpenColorIO")
    proc = cli("capture", "-o", tmp_path / "x.png", "--view", "Raw", "--ocio-config", tmp_path / "looks")
    assert_one_line_error(proc, 2, ["a folder, not a config file"])


def test_every_subpackage_and_data_file_is_packaged():
    """pyproject lists packages explicitly: a new subpackage or data folder must be added there."""
    import tomllib

    from support import ROOT

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vkclouds").rglob("__init__.py")}
    assert found <= listed, found - listed
    assert cfg["package-dir"]["vkclouds._spirv"] == "spirv"
    assert "*.toml" in cfg["package-data"]["vkclouds.presets"] and "*.spv" in cfg["package-data"]["vkclouds._spirv"]
