"""Bad input, faults and load: every case is one `vkclouds: error:` line, a non-zero exit and
nothing written (no target, no temp file); nothing corrupt is reported as success."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from support import ROOT, assert_one_line_error, cli, small_tmpfs

SMALL = ["--width", "48", "--height", "27", "--msaa", "1"]


def no_temp_files(folder: Path) -> None:
    left = [p.name for p in folder.iterdir() if p.name.startswith(".") and "tmp" in p.name]
    assert not left, left


# ---------------------------------------------------------------- NaN, inf, huge and out-of-range numbers
BAD_NUMBERS = [
    (["--camera", "nan,0,0"], "--camera must be three comma-separated finite numbers"),
    (["--camera", "inf,13,0"], "--camera must be three comma-separated finite numbers"),
    (["--camera", "1e30,13,0"], "--camera must be three comma-separated finite numbers"),
    (["--look-at", "nan,0,0"], "--look-at must be three comma-separated finite numbers"),
    (["--yaw", "inf"], "argument --yaw: must be a number from -3600 to 3600"),
    (["--yaw", "nan"], "argument --yaw: must be a number"),
    (["--pitch", "nan"], "argument --pitch: must be a number"),
    (["--fov", "inf"], "argument --fov"),
    (["--time", "nan"], "argument --time"),
    (["--time", "1e30"], "argument --time"),
    (["--width", "1e3"], "argument --width: an integer is needed"),
    (["--seed", "-1"], "argument --seed"),
    (["--set", "camera.position=nan,1,1"], "camera.position must hold finite numbers"),
    (["--set", "camera.position=1e30,1,1"], "camera.position components must be from -1e+06 to 1e+06"),
    (["--set", "camera.look_at=0,inf,0"], "camera.look_at must hold finite numbers"),
    (["--set", "camera.yaw=nan"], "camera.yaw must be a finite number"),
    (["--set", "camera.near=nan"], "camera.near"),
    (["--set", "light.sun_intensity=nan"], "light.sun_intensity must be a finite number"),
    (["--set", "light.sun_intensity=1e30"], "light.sun_intensity must be a number from 0 to 100"),
    (["--set", "light.sun_azimuth=inf"], "light.sun_azimuth must be a finite number"),
    (["--set", "light.ambient=-1"], "light.ambient must be a number from 0 to 10"),
    (["--set", "light.sun_color=nan,1,1"], "light.sun_color"),
    (["--set", "clouds.height=inf"], "clouds.height must be a finite number"),
    (["--set", "clouds.tiling=nan,1,1"], "clouds.tiling must hold finite numbers"),
    (["--set", "clouds.tiling=0,1,1"], "clouds.tiling components must be from 0.001 to 1000"),
    (["--set", "clouds.tiling=0"], "clouds.tiling: '0' is not a valid 3 comma-separated numbers"),
    (["--set", "clouds.scroll=inf,0,0"], "clouds.scroll must hold finite numbers"),
    (["--set", "clouds.scroll=20,0,0"], "clouds.scroll components must be from -10 to 10"),
    (["--set", "clouds.layers=nan:1"], "clouds.layers[0].tiling must be a finite number"),
    (["--set", "clouds.layers=1:inf"], "clouds.layers[0].weight must be a finite number"),
    (["--set", "clouds.displacement=nan"], "clouds.displacement must be a finite number"),
    (["--set", "clouds.displacement=101"], "clouds.displacement must be a number from 0 to 100"),
    (["--set", "fog.end=inf"], "fog.end"),
    (["--set", "fog.band=nan"], "fog.band"),
    (["--set", "background.seed=-5"], "background.seed must be an integer from 0 to 2147483647"),
    (["--set", "background.azimuth=nan"], "background.azimuth must be a finite number"),
    (["--set", "background.size=inf"], "background.size"),
    (["--set", "render.time=nan"], "render.time"),
    (["--set", "noise.size=3"], "noise.size must be an integer from 4"),
]


@pytest.mark.parametrize("args,contains", BAD_NUMBERS, ids=[" ".join(a) for a, _ in BAD_NUMBERS])
def test_bad_numbers_are_one_line_errors(tmp_path, args, contains):
    out = tmp_path / "c.png"
    assert_one_line_error(cli("capture", "-o", out, *args, *SMALL), 2, [contains])
    assert not list(tmp_path.iterdir())


BAD_PRESETS = [
    ("[camera]\nposition = [nan, 1.0, 1.0]\n", "camera.position must hold finite numbers"),
    ("[camera]\nposition = [1e30, 1.0, 1.0]\n", "camera.position components must be from"),
    ("[light]\nsun_intensity = inf\n", "light.sun_intensity must be a finite number"),
    ("[clouds]\nheight = -inf\n", "clouds.height must be a finite number"),
    ("[[objects]]\nkind = 'box'\nposition = [nan, 0.0, 0.0]\n", "objects[0].position must hold finite numbers"),
    ("[[objects]]\nkind = 'box'\nposition = [1e30, 0.0, 0.0]\n", "objects[0].position components must be from"),
    ("[[objects]]\nkind = 'sphere'\nsize = [inf, 1.0, 1.0]\n", "objects[0].size"),
    ("[background]\nseed = -5\n", "background.seed must be an integer from 0"),
    ("[clouds]\nlayers = [{tiling = nan, weight = 1.0}]\n", "clouds.layers[0].tiling must be a finite number"),
]


@pytest.mark.parametrize("text,contains", BAD_PRESETS)
def test_bad_preset_numbers(tmp_path, text, contains):
    preset = tmp_path / "p.toml"
    preset.write_text(text)
    assert_one_line_error(cli("capture", "-o", tmp_path / "c.png", "--preset", preset, *SMALL), 2, [contains])
    assert not (tmp_path / "c.png").exists()


BAD_FLAGS = [
    (["capture", "-o", "a.gif", "--duration", "nan"], "argument --duration"),
    (["capture", "-o", "a.gif", "--duration", "0"], "argument --duration: must be a number above 0"),
    (["capture", "-o", "a.gif", "--frames", "2", "--fps", "nan"], "argument --fps: must be a number above 0 and at most 240"),
    (["capture", "-o", "a.gif", "--frames", "2", "--fps", "0"], "argument --fps: must be a number above 0"),
    (["capture", "-o", "a.gif", "--frames", "2", "--duration", "1"], "either --duration or --frames"),
    (["capture", "-o", "a.gif", "--frames", "2", "--time", "999999.99", "--fps", "1"], "beyond render.time's range"),
    (["view", "--fps-cap", "nan"], "argument --fps-cap"),
    (["view", "--fps-cap", "-1"], "argument --fps-cap: must be a number from 0"),
    (["view", "--frames", "-1"], "argument --frames"),
    (["view", "--yaw", "inf"], "argument --yaw"),
    (["noise", "-o", "n.npy", "--size", "inf"], "argument --size: an integer is needed"),
    (["noise", "-o", "n.npy", "--supersample", "0"], "argument --supersample"),
    (["bench", "noise", "--repeats", "0"], "argument --repeats: must be an integer from 1"),
    (["bench", "noise", "--numpy-seconds", "nan"], "argument --numpy-seconds"),
    (["bench", "noise", "--local-size", "0,1,1"], "--local-size must be three positive integers"),
    (
        ["bench", "noise", "--local-size", "4096,1,1", "--size", "8", "--cells", "2", "--supersample", "1", "--numpy-seconds", "0", "--no-command"],
        "workgroup size 4096x1x1 is beyond",
    ),
    (["bench", "render", "--warmup", "-5"], "argument --warmup: must be an integer from 0"),
    (["bench", "render", "--frames", "0"], "argument --frames"),
]


@pytest.mark.parametrize("args,contains", BAD_FLAGS, ids=[" ".join(a) for a, _ in BAD_FLAGS])
def test_bad_flags_of_every_command(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith(("a.", "n.")) else a for a in args]
    assert_one_line_error(cli(*args, env={"DISPLAY": ""}), 2, [contains])
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------- usage errors and negative values
@pytest.mark.parametrize(
    "args,contains",
    [
        (["capture"], "the following arguments are required: -o/--output"),
        (["capture", "-o", "x.png", "--bogus"], "unrecognized arguments: --bogus"),
        (["capture", "-o", "x.png", "--msaa", "3"], "argument --msaa: invalid choice"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "the following arguments are required: COMMAND"),
    ],
)
def test_usage_errors_are_one_line_with_help_pointer(args, contains):
    line = assert_one_line_error(cli(*args), 2, [contains])
    assert "--help'" in line


def test_negative_values_after_a_space(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for args, out in ((["--camera", "-11,30,5", "--look-at", "-5,0,-40"], a), (["--camera=-11,30,5", "--look-at=-5,0,-40"], b)):
        proc = cli("capture", "-o", out, *args, *SMALL)
        assert proc.returncode == 0, proc.stderr
    from PIL import Image

    pa, pb = np.asarray(Image.open(a)), np.asarray(Image.open(b))
    assert np.array_equal(pa, pb)
    default = tmp_path / "d.png"
    cli("capture", "-o", default, *SMALL)
    assert not np.array_equal(pa, np.asarray(Image.open(default)))  # the flags did move the camera
    proc = cli("capture", "-o", tmp_path / "c.png", "--pitch", "-35", "--yaw", "-20", *SMALL)
    assert proc.returncode == 0, proc.stderr


# ---------------------------------------------------------------- output targets
def test_still_formats_follow_the_extension(tmp_path):
    from PIL import Image

    for ext, fmt in ((".png", "PNG"), (".jpg", "JPEG"), (".jpeg", "JPEG"), (".webp", "WEBP"), (".tif", "TIFF"), (".tiff", "TIFF")):
        out = tmp_path / f"c{ext}"
        proc = cli("capture", "-o", out, *SMALL)
        assert proc.returncode == 0, proc.stderr
        with Image.open(out) as img:
            assert img.format == fmt and img.size == (48, 27)
    assert cli("capture", "-o", tmp_path / "100%.png", *SMALL).returncode == 0  # a lone % is no pattern
    assert (tmp_path / "100%.png").is_file()
    no_temp_files(tmp_path)


@pytest.mark.parametrize(
    "target,contains",
    [
        ("c.bmp", "'.bmp' is not a format vkclouds writes; use .png, .jpg"),
        ("noext", "the name has no extension"),
        ("c.gif", "is an animation target: give --frames"),
        ("c.mp4", "is an animation target"),
        ("c_%04d.png", "is an animation target"),
        ("-", "cannot write to standard output"),
        ("x" * 300 + ".png", "the file name is too long for the filesystem"),
        ("missing/c.png", "folder"),
    ],
)
def test_bad_still_targets_refused_before_rendering(tmp_path, target, contains):
    t0 = time.perf_counter()
    proc = cli("capture", "-o", target if target == "-" else tmp_path / target, *SMALL)
    assert_one_line_error(proc, 2, [contains])
    assert "MSAA" not in proc.stdout and time.perf_counter() - t0 < 20
    assert not list(tmp_path.iterdir())


def test_other_commands_check_extensions(tmp_path):
    assert_one_line_error(cli("noise", "-o", tmp_path / "n.txt", "--size", "8", "--cells", "2"), 2, ["'.txt' is not a container", ".npy"])
    assert_one_line_error(
        cli("noise", "-o", tmp_path / "n.npy", "--size", "8", "--cells", "2", "--preview", tmp_path / "p.svg"), 2, ["'.svg' is not a format"]
    )
    assert_one_line_error(cli("view", "--screenshot", tmp_path / "s.bmp", env={"DISPLAY": ""}), 2, ["'.bmp' is not a format"])
    assert_one_line_error(cli("capture", "-o", tmp_path / "a.bmp", "--frames", "2", *SMALL), 2, ["'.bmp' is not a format", ".gif"])
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "pattern,contains",
    [
        ("f_{frame:q}.png", "bad sequence pattern"),
        ("f_{other}_{frame}.png", "no other {field}"),
        ("f_{frame}_{frame}.png", "no other {field}"),
        ("f_{0}.png", "no other {field}"),
        ("f_{frame.real.x}.png", "bad sequence pattern"),
        ("f_{frame.png", "bad sequence pattern"),
        ("f_%d_%d.png", "one %d"),
        ("f_%s.png", "one %d"),
        ("f_%04d.bmp", "'.bmp' is not a format"),
        ("f_{frame:0>4}.txt", "'.txt' is not a format"),
    ],
)
def test_sequence_patterns_checked_up_front(tmp_path, pattern, contains):
    assert_one_line_error(cli("capture", "-o", tmp_path / pattern, "--frames", "3", *SMALL), 2, [contains])
    assert not list(tmp_path.iterdir())


def test_good_sequence_patterns(tmp_path):
    proc = cli("capture", "-o", tmp_path / "f_{frame:03d}_100%%.png", "--frames", "2", *SMALL)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == ["f_000_100%%.png", "f_001_100%%.png"]
    proc = cli("capture", "-o", tmp_path / "g_%03d_100%%.jpg", "--frames", "2", *SMALL)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "g_001_100%.jpg").is_file()


def test_device_nodes_and_fifos_are_never_replaced(tmp_path):
    link = tmp_path / "null.png"
    link.symlink_to("/dev/null")
    fifo = tmp_path / "fifo.png"
    os.mkfifo(fifo)
    for target in (link, fifo):
        assert_one_line_error(
            subprocess.run([sys.executable, "-m", "vkclouds", "capture", "-o", str(target), *SMALL], capture_output=True, text=True, timeout=60),
            2,
            ["not a regular file"],
        )
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink()
    npy_fifo = tmp_path / "fifo.npy"
    os.mkfifo(npy_fifo)
    assert_one_line_error(cli("noise", "-o", npy_fifo, "--size", "8", "--cells", "2"), 2, ["a FIFO, not a regular file"])
    assert stat.S_ISFIFO(os.lstat(npy_fifo).st_mode)
    no_temp_files(tmp_path)


def test_a_symlink_target_is_written_through(tmp_path):
    real = tmp_path / "real.png"
    real.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(real)
    assert cli("capture", "-o", link, *SMALL).returncode == 0
    assert link.is_symlink() and real.read_bytes().startswith(b"\x89PNG")


# ---------------------------------------------------------------- failed encoders, full disks
@pytest.fixture
def fake_ffmpeg(tmp_path):
    """An ffmpeg that reads a little, complains and fails (as on a full disk), or exits 0 having
    written a broken file (what a crashed muxer leaves)."""

    def make(mode: str) -> dict:
        exe = tmp_path / f"ffmpeg-{mode}"
        if mode == "fails":
            body = 'head -c 1000 >/dev/null; echo "av_interleaved_write_frame(): No space left on device" >&2; exit 1'
        else:
            body = (
                'case "$*" in *-progress*) echo "moov atom not found" >&2; exit 1;; esac\n'
                'cat >/dev/null; for a; do last="$a"; done; printf junk > "$last"; exit 0'
            )
        exe.write_text(f"#!/bin/sh\n{body}\n")
        exe.chmod(0o755)
        return {"IMAGEIO_FFMPEG_EXE": str(exe)}

    return make


@pytest.mark.parametrize(
    "mode,contains", [("fails", "ffmpeg failed (exit 1): av_interleaved_write_frame(): No space left on device"), ("broken", "ffmpeg cannot read")]
)
def test_failed_video_encode_is_an_error(tmp_path, fake_ffmpeg, mode, contains):
    out = tmp_path / "out" / "a.mp4"
    out.parent.mkdir()
    proc = cli("capture", "-o", out, "--frames", "30", *SMALL, env=fake_ffmpeg(mode))
    assert_one_line_error(proc, 2, [contains])
    assert not list(out.parent.iterdir())


@pytest.fixture
def small_disk(tmp_path):
    """A 200 KB tmpfs."""
    yield from small_tmpfs(tmp_path, "200k")


def test_full_disk_leaves_nothing_and_fails(small_disk):
    for args, contains in (
        (["-o", small_disk / "a.mp4", "--frames", "120", "--width", "640", "--height", "360"], "No space left on device"),
        (["-o", small_disk / "a.gif", "--frames", "20", "--width", "320", "--height", "180"], "No space left on device"),
        (["-o", small_disk / "a.png", "--width", "1280", "--height", "720"], "No space left on device"),
    ):
        assert_one_line_error(cli("capture", *args, "--msaa", "1"), 2, [contains])
        assert not list(small_disk.iterdir())
    assert_one_line_error(cli("noise", "-o", small_disk / "n.npy", "--size", "64"), 2, ["No space left on device"])
    assert not list(small_disk.iterdir())


# ---------------------------------------------------------------- signals and stale temp files
@pytest.mark.parametrize("sig,status", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_signal_during_a_video_removes_the_temp_file(tmp_path, sig, status):
    out = tmp_path / "a.mp4"
    proc = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "capture", "-o", str(out), "--frames", "100000", *SMALL],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not any(p.name.endswith(".vkclouds-tmp") and p.stat().st_size > 0 for p in tmp_path.iterdir()):
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    word = {signal.SIGTERM: "terminated", signal.SIGINT: "interrupted", signal.SIGHUP: "hung up"}[sig]
    assert [ln for ln in err.splitlines() if ln.strip()] == [f"vkclouds: {word}"]
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []


def test_stale_temp_files_are_swept(tmp_path):
    old = tmp_path / ".c.png.0a1b2c3d.vkclouds-tmp"
    older_style = tmp_path / ".c.png.k2j_x9zq.tmp"
    fresh = tmp_path / ".c.png.ffffffff.vkclouds-tmp"
    foreign = tmp_path / ".notes.txt"
    for p in (old, older_style, fresh, foreign):
        p.write_bytes(b"x" * 100)
    hour_ago = time.time() - 2 * 3600
    for p in (old, older_style, foreign):
        os.utime(p, (hour_ago, hour_ago))
    assert cli("capture", "-o", tmp_path / "c.png", *SMALL).returncode == 0
    # only our own marker is swept: a `.NAME.XXXXXXXX.tmp` may be another program's
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == sorted([fresh.name, foreign.name, older_style.name, "c.png"])


# ---------------------------------------------------------------- the noise cache verifies everything
def _cache_file(cache_dir: Path) -> Path:
    files = list((cache_dir / "noise").glob("*.vkn"))
    assert len(files) == 1, files
    return files[0]


def _resign(raw: bytes, edit) -> bytes:
    """Rewrite the header with ``edit(header)`` and a matching header checksum: only the field
    checks can catch what it does."""
    import hashlib

    from vkclouds.worley.cache import MAGIC

    hlen = int.from_bytes(raw[len(MAGIC) : len(MAGIC) + 8], "little")
    start = len(MAGIC) + 40
    header = json.loads(raw[start : start + hlen])
    edit(header)
    new = json.dumps(header, sort_keys=True).encode()
    return MAGIC + len(new).to_bytes(8, "little") + hashlib.sha256(new).digest() + new + raw[start + hlen :]


def _flip_means_digit(raw: bytes) -> bytes:
    i = raw.index(b'"means": [0.') + len(b'"means": [0.')
    digit = raw[i : i + 1]
    return raw[:i] + (b"1" if digit != b"1" else b"2") + raw[i + 1 :]


CACHE_DAMAGE = {
    "a digit of means flipped": (_flip_means_digit, "header checksum mismatch"),
    "means []": (lambda raw: _resign(raw, lambda h: h.update(means=[])), "are not 1 finite numbers"),
    "means 'abc'": (lambda raw: _resign(raw, lambda h: h.update(means="abc")), "are not 1 finite numbers"),
    "means off, re-signed": (lambda raw: _resign(raw, lambda h: h.update(means=[h["means"][0] + 0.01])), "disagree with the payload"),
    "other params, re-signed": (lambda raw: _resign(raw, lambda h: h["params"].update(seed=99)), "params is"),
    "other shape, re-signed": (lambda raw: _resign(raw, lambda h: h.update(shape=[8, 8, 8, 1])), "shape is"),
    "payload bit": (lambda raw: raw[:-5] + bytes([raw[-5] ^ 1]) + raw[-4:], "payload checksum mismatch"),
    "truncated": (lambda raw: raw[:-1], "payload is"),
    "header length huge": (lambda raw: raw[:10] + (10**9).to_bytes(8, "little") + raw[18:], "bad header length"),
    "empty": (lambda raw: b"", "bad magic"),
}


@pytest.mark.parametrize("damage", list(CACHE_DAMAGE))
def test_damaged_cache_is_discarded_with_a_warning(tmp_path, damage):
    cache_dir = tmp_path / "cache"
    env = {"VKCLOUDS_CACHE_DIR": str(cache_dir)}
    args = ["noise", "--size", "16", "--cells", "4", "--supersample", "2"]
    assert cli(*args, "-o", tmp_path / "a.npy", env=env).returncode == 0
    path = _cache_file(cache_dir)
    edit, why = CACHE_DAMAGE[damage]
    path.write_bytes(edit(path.read_bytes()))
    proc = cli(*args, "-o", tmp_path / "b.npy", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "generated in" in proc.stdout and "from the cache" not in proc.stdout
    assert "is invalid (" in proc.stderr and why in proc.stderr and "regenerating" in proc.stderr, proc.stderr
    assert np.array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))
    proc = cli(*args, "-o", tmp_path / "c.npy", env=env)  # rewritten whole: the next run uses it
    assert "from the cache" in proc.stdout and not proc.stderr.strip(), proc.stderr


def test_stale_temp_files_are_swept_from_the_cache(tmp_path):
    noise = tmp_path / "cache" / "noise"
    noise.mkdir(parents=True)
    stale = noise / ".abc.vkn.12345678.vkclouds-tmp"
    stale.write_bytes(b"x" * 1000)
    old = time.time() - 7200
    os.utime(stale, (old, old))
    proc = cli(
        "noise", "-o", tmp_path / "a.npy", "--size", "16", "--cells", "4", "--supersample", "1", env={"VKCLOUDS_CACHE_DIR": str(tmp_path / "cache")}
    )
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists() and len(list(noise.glob("*.vkn"))) == 1


def test_fifo_preset_is_refused(tmp_path):
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    proc = subprocess.run(
        [sys.executable, "-m", "vkclouds", "capture", "-o", str(tmp_path / "c.png"), "--preset", str(fifo)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert_one_line_error(proc, 2, ["not a regular file"])


def test_fifo_in_place_of_the_cache_file_does_not_hang(tmp_path):
    cache_dir = tmp_path / "cache"
    env = {**os.environ, "VKCLOUDS_CACHE_DIR": str(cache_dir)}
    args = [sys.executable, "-m", "vkclouds", "noise", "--size", "16", "--cells", "4", "--supersample", "2"]
    assert subprocess.run([*args, "-o", str(tmp_path / "a.npy")], env=env, capture_output=True, timeout=60).returncode == 0
    path = _cache_file(cache_dir)
    path.unlink()
    os.mkfifo(path)
    proc = subprocess.run([*args, "-o", str(tmp_path / "b.npy")], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "not a regular file" in proc.stderr, proc.stderr
    assert path.is_file()


# ---------------------------------------------------------------- bounded tools and inputs
def test_check_shaders_refuses_fifos_and_reads_binary(tmp_path):
    fifo = tmp_path / "x.frag"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "vkclouds", "check-shaders", str(fifo), "--no-device"], capture_output=True, text=True, timeout=60)
    assert_one_line_error(proc, 2, ["not a regular file"])
    binary = tmp_path / "bin" / "b.frag"
    binary.parent.mkdir()
    binary.write_bytes(b"#version 450\nvoid main() { \xff\xfe }\n")
    proc = cli("check-shaders", binary.parent, "--no-device")
    assert proc.returncode == 1 and f"{binary}:2:15: error: not UTF-8 text: byte 0xff" in proc.stdout, proc.stdout
    assert "Traceback" not in proc.stderr + proc.stdout


def test_check_shaders_into_a_closed_pipe(tmp_path):
    proc = subprocess.run(
        f"{sys.executable} -m vkclouds check-shaders {ROOT / 'glsl'} --no-device --json | head -c 10 >/dev/null",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Error" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("variable", ["VK_ICD_FILENAMES", "VK_DRIVER_FILES"])
@pytest.mark.parametrize("command", [["devices"], ["capture", "-o", "{d}/c.png", "--width", "8", "--height", "8"]])
def test_a_manifest_that_is_not_json_is_named(tmp_path, variable, command):
    """(through either variable, and for a capture too, where the loader fails before the
    instance with VK_ERROR_OUT_OF_HOST_MEMORY)"""
    bad = tmp_path / "icd.json"
    bad.write_text("garbage{")
    proc = cli(*[c.format(d=tmp_path) for c in command], env={variable: str(bad)})
    assert_one_line_error(proc, 2, ["no usable Vulkan driver", f"{bad} is not valid JSON", variable])
    assert not (tmp_path / "c.png").exists()


def test_broken_driver_manifest_is_named(tmp_path):
    lib = tmp_path / "lib.json"
    lib.write_text(json.dumps({"file_format_version": "1.0.0", "ICD": {"library_path": "/nonexistent/libvk.so", "api_version": "1.3.0"}}))
    assert_one_line_error(
        cli("capture", "-o", tmp_path / "c.png", env={"VK_ICD_FILENAMES": str(lib)}), 2, ["/nonexistent/libvk.so that does not exist"]
    )
    assert not (tmp_path / "c.png").exists()


def test_include_cycle_is_bounded(tmp_path, monkeypatch):
    from vkclouds.shadercheck import tools as shadertools

    monkeypatch.setattr(shadertools, "TOOL_MEMORY", 256 << 20)
    (tmp_path / "a.glsl").write_text('#include "b.glsl"\n')
    (tmp_path / "b.glsl").write_text('#include "a.glsl"\n')
    main = tmp_path / "m.frag"
    main.write_text('#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "a.glsl"\nvoid main() {}\n')
    t0 = time.perf_counter()
    diags = shadertools.compile_glsl(main, tmp_path / "m.spv", include_dirs=[tmp_path])
    assert time.perf_counter() - t0 < shadertools.TOOL_TIMEOUT_S + 5
    assert [d.severity for d in diags] == ["error"] and "#include cycle" in diags[0].message


def test_tool_timeout_is_reported():
    from vkclouds.shadercheck import tools as shadertools

    t0 = time.perf_counter()
    run = shadertools.run_tool(["sleep", "5"], timeout_s=0.5)
    assert time.perf_counter() - t0 < 3 and run.failure.startswith("sleep did not finish within")
