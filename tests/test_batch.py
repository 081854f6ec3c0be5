"""Batch renders spread over machines: shards of an image sequence (by flag, Slurm array or
Kubernetes Indexed Job), resuming, and `vkclouds encode` joining the frames."""

from __future__ import annotations

import contextlib
import subprocess
import sys

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli
from PIL import Image

from vkclouds.config import Config, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.jobs import BakeRequest, CaptureRequest, NoiseRequest
from vkclouds.noise_params import NoiseParams, to_float
from vkclouds.renderer.scene import Scene
from vkclouds.worley.reference import reference_volume

SMALL = ["--width", "48", "--height", "27", "--msaa", "1", "--time", "1.5", "--fps", "12"]


def _seq(folder):
    return sorted(p.name for p in folder.iterdir() if p.suffix == ".png")


def test_three_shards_equal_the_unsharded_sequence(tmp_path):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    whole.mkdir()
    parts.mkdir()
    assert run_cli("capture", "-o", whole / "f_%03d.png", "--frames", "8", *SMALL).returncode == 0
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "vkclouds", "capture", "-o", str(parts / "f_%03d.png"), "--frames", "8", *SMALL, "--shard", f"{i}/3"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(3)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert "shard 0/3: rendered 3" in outs[0][0] and "shard 2/3: rendered 2" in outs[2][0]
    assert _seq(parts) == _seq(whole) == [f"f_{i:03d}.png" for i in range(8)]
    for name in _seq(whole):
        assert (parts / name).read_bytes() == (whole / name).read_bytes(), name
    # a shard run again resumes: nothing left to do
    proc = run_cli("capture", "-o", parts / "f_%03d.png", "--frames", "8", *SMALL, "--shard", "1/3")
    assert proc.returncode == 0 and "rendered 0, 3 already complete" in proc.stdout
    # a broken frame is rendered again
    (parts / "f_004.png").write_bytes(b"half a png")
    proc = run_cli("capture", "-o", parts / "f_%03d.png", "--frames", "8", *SMALL, "--shard", "1/3")
    assert "rendered 1, 2 already complete" in proc.stdout and (parts / "f_004.png").read_bytes() == (whole / "f_004.png").read_bytes()


def test_shards_from_batch_systems(tmp_path):
    env = {"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "2"}  # --array=1-2: task 3?
    assert_one_line_error(
        run_cli("capture", "-o", tmp_path / "f_%03d.png", "--frames", "4", *SMALL, "--shard", "auto", env=env), 2, ["shard 2/2 from the Slurm"]
    )
    env = {"SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "2"}
    proc = run_cli("capture", "-o", tmp_path / "f_%03d.png", "--frames", "4", *SMALL, "--shard", "auto", env=env)
    assert proc.returncode == 0 and _seq(tmp_path) == ["f_001.png", "f_003.png"]
    proc = run_cli("capture", "-o", tmp_path / "g_%03d.png", "--frames", "4", *SMALL, "--shard-count", "2", env={"JOB_COMPLETION_INDEX": "0"})
    assert proc.returncode == 0 and [n for n in _seq(tmp_path) if n.startswith("g_")] == ["g_000.png", "g_002.png"]
    # the batch system's variables alone shard nothing (a task may render a whole animation of
    # its own), with a note on stderr; a GIF there is fine
    proc = run_cli("capture", "-o", tmp_path / "h_%03d.png", "--frames", "4", *SMALL, env={"JOB_COMPLETION_INDEX": "0"})
    assert proc.returncode == 0 and [n for n in _seq(tmp_path) if n.startswith("h_")] == [f"h_{i:03d}.png" for i in range(4)]
    assert "--shard auto" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert run_cli("capture", "-o", tmp_path / "a.gif", "--frames", "2", *SMALL, env=env).returncode == 0
    # --shard-count without the Indexed Job's index is an error, not a whole render
    assert_one_line_error(
        run_cli("capture", "-o", tmp_path / "k_%03d.png", "--frames", "4", *SMALL, "--shard-count", "2"), 2, ["JOB_COMPLETION_INDEX", "not set"]
    )
    assert_one_line_error(
        run_cli("capture", "-o", tmp_path / "k_%03d.png", "--frames", "4", *SMALL, "--shard", "auto"), 2, ["--shard auto", "neither is set"]
    )


def test_a_panorama_sequence_takes_its_shard(tmp_path):
    pattern = tmp_path / "p_%02d.png"
    proc = run_cli("capture", "--panorama", "-o", pattern, "--width", "64", "--frames", "4", "--msaa", "1", "--shard", "1/2")
    assert proc.returncode == 0, proc.stderr
    assert _seq(tmp_path) == ["p_01.png", "p_03.png"]
    assert_one_line_error(
        run_cli("capture", "--panorama", "-o", tmp_path / "p.mp4", "--width", "64", "--frames", "4", "--shard", "1/2"),
        2,
        ["a sharded render writes an image sequence"],
    )


@pytest.mark.parametrize(
    "args,contains",
    [
        (["-o", "f_%03d.png", "--frames", "4", "--shard", "3/2"], "shard 3/2 from --shard"),
        (["-o", "f_%03d.png", "--frames", "4", "--shard", "0/0"], "shard 0/0"),
        (["-o", "f_%03d.png", "--frames", "4", "--shard", "x"], "--shard wants I/N"),
        (["-o", "a.mp4", "--frames", "4", "--shard", "0/2"], "a sharded render writes an image sequence"),
        (["-o", "c.png", "--shard", "0/2"], "--shard splits an animation"),
    ],
)
def test_bad_shards(tmp_path, args, contains):
    args = [str(tmp_path / a) if "." in a and not a[0].isdigit() else a for a in args]
    assert_one_line_error(run_cli("capture", *args, *SMALL), 2, [contains])
    assert _seq(tmp_path) == []


def test_encode_joins_a_sequence(tmp_path):
    import imageio.v3 as iio

    assert run_cli("capture", "-o", tmp_path / "f_{frame:02d}.png", "--frames", "5", *SMALL).returncode == 0
    proc = run_cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "f.mp4", "--fps", "12")
    assert proc.returncode == 0 and "5 frames" in proc.stdout, proc.stderr
    assert len(list(iio.imiter(tmp_path / "f.mp4"))) == 5
    proc = run_cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "f.gif")
    assert proc.returncode == 0
    assert_one_line_error(run_cli("encode", tmp_path / "none_%03d.png", "-o", tmp_path / "n.mp4"), 2, ["no frames"])
    assert_one_line_error(run_cli("encode", tmp_path / "plain.png", "-o", tmp_path / "n.mp4"), 2, ["wants a sequence pattern"])
    assert_one_line_error(run_cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "n.bmp"), 2, ["'.bmp' is not a format"])


def _on_a_terminal(args, tmp_path):
    """Run the CLI with stdout and stderr on a pseudo-terminal; everything it printed."""
    import os
    import pty

    pid, fd = pty.fork()
    if pid == 0:  # the child: the CLI, on the terminal
        os.execv(sys.executable, [sys.executable, "-m", "vkclouds", *map(str, args)])
    out = b""
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, out
    return out.decode("utf-8", "replace")


def test_progress_bars_only_on_a_terminal(tmp_path):
    args = ["capture", "-o", tmp_path / "f_%03d.png", "--frames", "6", *SMALL]
    shown = _on_a_terminal(args, tmp_path)
    assert "frames:" in shown and "/6 [" in shown, shown
    quiet = _on_a_terminal([*args[:2], tmp_path / "g_%03d.png", *args[3:], "--quiet"], tmp_path)
    assert "frames:" not in quiet and "it/s" not in quiet and "frame/s" not in quiet
    piped = run_cli("capture", "-o", tmp_path / "h_%03d.png", "--frames", "6", *SMALL)
    assert piped.returncode == 0 and piped.stderr == "" and "frame/s" not in piped.stdout


def test_a_big_volume_shows_its_progress_in_slabs(tmp_path):
    """A volume of 2^28 sub-samples or more is dispatched in z slabs under a progress bar on a
    terminal (and in one dispatch otherwise); the slabs make the same texels as one dispatch."""
    out, piped = tmp_path / "big.npy", tmp_path / "piped.npy"
    args = ["noise", "--size", "256", "--supersample", "4", "--cells", "4", "--no-cache"]  # 256^3 x 64 = 2^30
    shown = _on_a_terminal([*args, "-o", out], tmp_path)
    assert "noise:" in shown and "slab" in shown, shown
    assert run_cli(*args, "-o", piped).returncode == 0
    a, b = np.load(out), np.load(piped)
    assert a.shape == (256, 256, 256) and np.array_equal(a, b)


def test_slabs_cover_the_dispatch_once(ctx):
    from vkclouds.noise_params import NoiseParams
    from vkclouds.worley.volume import NoiseGenerator, slabs

    gen = NoiseGenerator(ctx, NoiseParams(size=40, cells=(2,), supersample=1))
    try:
        gz = gen.groups()[2]
        for parts in (1, 3, 7, 32, 1000):
            runs = slabs(gen, parts)
            assert runs[0][0] == 0 and sum(c for _, c in runs) == gz
            assert all(a + c == b for (a, c), (b, _) in zip(runs, runs[1:], strict=False))
    finally:
        gen.close()


def test_a_capture_request_is_the_cli_s_job_from_python(ctx, tmp_path):
    """jobs.CaptureRequest is what `vkclouds capture` maps its flags to: one validate() (every
    combination checked before any GPU work, in the CLI's words) and one run(), which a Python
    caller uses as the CLI does; the still it writes is the renderer's frame."""
    cfg = apply_overrides(Config(), ["render.width=64", "render.height=40", "render.msaa=1"]).validate()
    kinds = {
        CaptureRequest(cfg, "a.png").kind: "still",
        CaptureRequest(cfg, "a.mp4", frames=3).kind: "animation",
        CaptureRequest(cfg, "a.exr", aov="depth").kind: "aov",
        CaptureRequest(cfg, "a.ktx2", cubemap=True).kind: "cube",
        CaptureRequest(cfg, "a.ktx2", cubemap=True, duration=1.0).kind: "cube animation",
        CaptureRequest(cfg, "a.png", panorama=True, frames=2).kind: "panorama animation",
    }
    assert list(kinds) == list(kinds.values())
    for request, message in (
        (CaptureRequest(cfg, "a.png", mips=True), "--mips applies to cube maps"),
        (CaptureRequest(cfg, "a.png", convention="unity"), "--convention unity arranges a skybox"),
        (CaptureRequest(cfg, "a.png", aov="depth"), "--aov writes one multi-layer OpenEXR"),
        (CaptureRequest(cfg, "a.mp4", frames=2, duration=1.0), "give either --duration or --frames, not both"),
    ):
        with pytest.raises(ConfigError, match=message):
            request.validate().run(lambda: pytest.fail("a bad request opened a device"))
    out = tmp_path / "still.png"
    line = CaptureRequest(cfg, str(out)).validate().run(lambda: contextlib.nullcontext(ctx))
    assert line.startswith(f"{out}: 64x40, 1x MSAA")
    s = Scene.open(ctx, cfg)
    try:
        want = s.render(cfg)[..., :3]
    finally:
        s.close()
    assert np.array_equal(np.asarray(Image.open(out).convert("RGB")), want)


def test_the_noise_and_bake_requests_are_the_cli_s_jobs_from_python(ctx, tmp_path):
    """jobs.NoiseRequest and jobs.BakeRequest check what `vkclouds noise` and `bake-mesh` check,
    in the same words, before any GPU work; a noise request run in process writes the volume the
    generator makes (its numpy reference's texels)."""
    params = NoiseParams(size=16, cells=(4,), supersample=1)
    for request, message in (
        (NoiseRequest(params, str(tmp_path / "n.ktx2"), as_float=True), "--float applies to .npy"),
        (NoiseRequest(params, str(tmp_path / "n.png"), preview=str(tmp_path / "n.png")), "is the volume's own file"),
        (BakeRequest(Config(), "m.obj", str(tmp_path / "m.glb"), frames=0), "--frames must be at least 1"),
        (BakeRequest(Config(), "m.obj", str(tmp_path / "m.glb"), frames=1, sequence=True), "--sequence numbers one file a frame"),
    ):
        with pytest.raises(ConfigError, match=message):
            request.validate()
    out = tmp_path / "n.npy"
    lines = NoiseRequest(params, str(out), use_cache=False).validate().run(lambda fmt: contextlib.nullcontext(ctx))
    assert lines[0].startswith(f"{out}: 16x16x16 r16f, cells 4")
    got = to_float(np.load(out)).reshape(16, 16, 16)
    assert np.abs(got - reference_volume(params)[..., 0]).max() < 2e-3
