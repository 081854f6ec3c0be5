"""Batch renders spread over machines: shards of an image sequence (by flag, Slurm array or
Kubernetes Indexed Job), resuming, and `vkclouds encode` joining the frames."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from support import assert_one_line_error, cli

SMALL = ["--width", "48", "--height", "27", "--msaa", "1", "--time", "1.5", "--fps", "12"]


def _seq(folder):
    return sorted(p.name for p in folder.iterdir() if p.suffix == ".png")


def test_three_shards_equal_the_unsharded_sequence(tmp_path):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    whole.mkdir()
    parts.mkdir()
    assert cli("capture", "-o", whole / "f_%03d.png", "--frames", "8", *SMALL).returncode == 0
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
    proc = cli("capture", "-o", parts / "f_%03d.png", "--frames", "8", *SMALL, "--shard", "1/3")
    assert proc.returncode == 0 and "rendered 0, 3 already complete" in proc.stdout
    # a broken frame is rendered again
    (parts / "f_004.png").write_bytes(b"half a png")
    proc = cli("capture", "-o", parts / "f_%03d.png", "--frames", "8", *SMALL, "--shard", "1/3")
    assert "rendered 1, 2 already complete" in proc.stdout and (parts / "f_004.png").read_bytes() == (whole / "f_004.png").read_bytes()


def test_shards_from_batch_systems(tmp_path):
    env = {"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "2"}  # --array=1-2: task 3?
    assert_one_line_error(
        cli("capture", "-o", tmp_path / "f_%03d.png", "--frames", "4", *SMALL, "--shard", "auto", env=env), 2, ["shard 2/2 from the Slurm"]
    )
    env = {"SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "2"}
    proc = cli("capture", "-o", tmp_path / "f_%03d.png", "--frames", "4", *SMALL, "--shard", "auto", env=env)
    assert proc.returncode == 0 and _seq(tmp_path) == ["f_001.png", "f_003.png"]
    proc = cli("capture", "-o", tmp_path / "g_%03d.png", "--frames", "4", *SMALL, "--shard-count", "2", env={"JOB_COMPLETION_INDEX": "0"})
    assert proc.returncode == 0 and [n for n in _seq(tmp_path) if n.startswith("g_")] == ["g_000.png", "g_002.png"]
    # the batch system's variables alone shard nothing (a task may render a whole animation of
    # its own), with a note on stderr; a GIF there is fine
    proc = cli("capture", "-o", tmp_path / "h_%03d.png", "--frames", "4", *SMALL, env={"JOB_COMPLETION_INDEX": "0"})
    assert proc.returncode == 0 and [n for n in _seq(tmp_path) if n.startswith("h_")] == [f"h_{i:03d}.png" for i in range(4)]
    assert "--shard auto" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert cli("capture", "-o", tmp_path / "a.gif", "--frames", "2", *SMALL, env=env).returncode == 0
    # --shard-count without the Indexed Job's index is an error, not a whole render
    assert_one_line_error(
        cli("capture", "-o", tmp_path / "k_%03d.png", "--frames", "4", *SMALL, "--shard-count", "2"), 2, ["JOB_COMPLETION_INDEX", "not set"]
    )
    assert_one_line_error(
        cli("capture", "-o", tmp_path / "k_%03d.png", "--frames", "4", *SMALL, "--shard", "auto"), 2, ["--shard auto", "neither is set"]
    )


def test_a_panorama_sequence_takes_its_shard(tmp_path):
    pattern = tmp_path / "p_%02d.png"
    proc = cli("capture", "--panorama", "-o", pattern, "--width", "64", "--frames", "4", "--msaa", "1", "--shard", "1/2")
    assert proc.returncode == 0, proc.stderr
    assert _seq(tmp_path) == ["p_01.png", "p_03.png"]
    assert_one_line_error(
        cli("capture", "--panorama", "-o", tmp_path / "p.mp4", "--width", "64", "--frames", "4", "--shard", "1/2"),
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
    assert_one_line_error(cli("capture", *args, *SMALL), 2, [contains])
    assert _seq(tmp_path) == []


def test_encode_joins_a_sequence(tmp_path):
    import imageio.v3 as iio

    assert cli("capture", "-o", tmp_path / "f_{frame:02d}.png", "--frames", "5", *SMALL).returncode == 0
    proc = cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "f.mp4", "--fps", "12")
    assert proc.returncode == 0 and "5 frames" in proc.stdout, proc.stderr
    assert len(list(iio.imiter(tmp_path / "f.mp4"))) == 5
    proc = cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "f.gif")
    assert proc.returncode == 0
    assert_one_line_error(cli("encode", tmp_path / "none_%03d.png", "-o", tmp_path / "n.mp4"), 2, ["no frames"])
    assert_one_line_error(cli("encode", tmp_path / "plain.png", "-o", tmp_path / "n.mp4"), 2, ["wants a sequence pattern"])
    assert_one_line_error(cli("encode", tmp_path / "f_{frame:02d}.png", "-o", tmp_path / "n.bmp"), 2, ["'.bmp' is not a format"])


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
    piped = cli("capture", "-o", tmp_path / "h_%03d.png", "--frames", "6", *SMALL)
    assert piped.returncode == 0 and piped.stderr == "" and "frame/s" not in piped.stdout


def test_a_big_volume_shows_its_progress_in_slabs(tmp_path):
    """A volume of 2^28 sub-samples or more is dispatched in z slabs under a progress bar on a
    terminal (and in one dispatch otherwise); the slabs make the same texels as one dispatch."""
    out, piped = tmp_path / "big.npy", tmp_path / "piped.npy"
    args = ["noise", "--size", "256", "--supersample", "4", "--cells", "4", "--no-cache"]  # 256^3 x 64 = 2^30
    shown = _on_a_terminal([*args, "-o", out], tmp_path)
    assert "noise:" in shown and "slab" in shown, shown
    assert cli(*args, "-o", piped).returncode == 0
    a, b = np.load(out), np.load(piped)
    assert a.shape == (256, 256, 256) and np.array_equal(a, b)
