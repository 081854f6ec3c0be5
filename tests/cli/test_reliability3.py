"""Reliability, third round: resumed sequences that trust only whole frames, encode's gaps,
a Renderer shared by threads, check-shaders stopping when told, damaged caches."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from support import assert_one_line_error, cli, run_cli, small_tmpfs

S = ["--width", "32", "--height", "18", "--msaa", "1"]


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a CI runner's background job may ignore SIGINT; Python then would too


# ---------------------------------------------------------------- sequences: re-runs, FIFOs, frames that are not whole
def test_rerunning_a_sequence_skips_its_frames_and_says_so(tmp_path):
    pattern = str(tmp_path / "f_%04d.png")
    first = cli("capture", "-o", pattern, "--frames", "3", *S)
    assert first.returncode == 0, first.stderr
    stamps = [os.stat(tmp_path / f"f_{i:04d}.png").st_mtime_ns for i in range(3)]
    again = cli("capture", "-o", pattern, "--frames", "3", *S)
    assert again.returncode == 0, again.stderr
    assert "rendered 0, 3 already complete" in again.stdout and "shard" not in again.stdout, again.stdout
    assert [os.stat(tmp_path / f"f_{i:04d}.png").st_mtime_ns for i in range(3)] == stamps


@pytest.mark.parametrize("command", ["capture", "shard", "encode"])
def test_a_fifo_where_a_frame_should_be_is_refused_not_read(tmp_path, command):
    pattern = str(tmp_path / "e_%04d.png")
    for i in (0, 1):
        Image.new("RGB", (32, 18)).save(tmp_path / f"e_{i:04d}.png")
    os.mkfifo(tmp_path / "e_0002.png")
    args = {
        "capture": ["capture", "-o", pattern, "--frames", "3", *S],
        "shard": ["capture", "-o", pattern, "--frames", "3", "--shard", "0/2", *S],
        "encode": ["encode", pattern, "-o", str(tmp_path / "e.mp4")],
    }[command]
    proc = subprocess.run([sys.executable, "-m", "vkclouds", *args], capture_output=True, text=True, timeout=120)
    assert_one_line_error(proc, contains=("e_0002.png", "a FIFO"))
    assert not (tmp_path / "e.mp4").exists()


def _png_with_corrupt_data(src: Path, dst: Path) -> None:
    """``src`` with bytes of its IDAT stream changed and every chunk CRC recomputed."""
    raw = bytearray(src.read_bytes())
    pos, out = 8, bytearray(raw[:8])
    while pos < len(raw):
        length, kind = struct.unpack(">I4s", raw[pos : pos + 8])
        data = bytearray(raw[pos + 8 : pos + 8 + length])
        if kind == b"IDAT":
            data[len(data) // 2] ^= 0x55
            data[-5] ^= 0x01  # the Adler-32 too
        out += struct.pack(">I4s", length, kind) + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        pos += 12 + length
    dst.write_bytes(bytes(out))


def test_resume_counts_only_frames_that_decode_whole_at_the_jobs_size(tmp_path):
    from vkclouds.writers import complete_image

    rng = np.random.default_rng(1)
    pixels = rng.integers(0, 255, (18, 32, 3), dtype=np.uint8)
    good = tmp_path / "good.png"
    Image.fromarray(pixels).save(good)
    assert complete_image(str(good), (32, 18))
    Image.fromarray(pixels).save(tmp_path / "other.png")
    assert not complete_image(str(tmp_path / "other.png"), (64, 36)), "a frame of another size"
    _png_with_corrupt_data(good, tmp_path / "corrupt.png")
    with Image.open(tmp_path / "corrupt.png") as img:
        img.verify()  # the chunk CRCs hold: Pillow alone would call it whole
    assert not complete_image(str(tmp_path / "corrupt.png"), (32, 18))
    Image.fromarray(pixels).save(tmp_path / "whole.jpg", quality=95)
    data = (tmp_path / "whole.jpg").read_bytes()
    (tmp_path / "cut.jpg").write_bytes(data[: len(data) * 2 // 3])
    assert complete_image(str(tmp_path / "whole.jpg"), (32, 18))
    assert not complete_image(str(tmp_path / "cut.jpg"), (32, 18)), "a truncated JPEG"
    Image.fromarray(pixels).save(tmp_path / "jpeg_named.png", format="JPEG")
    assert not complete_image(str(tmp_path / "jpeg_named.png"), (32, 18)), "a JPEG named .png"

    pattern = str(tmp_path / "r_%04d.png")
    Image.new("RGB", (64, 36)).save(tmp_path / "r_0000.png")  # an earlier job's frame, another size
    _png_with_corrupt_data(good, tmp_path / "r_0001.png")
    proc = cli("capture", "-o", pattern, "--frames", "3", *S)
    assert proc.returncode == 0, proc.stderr
    assert "already complete" not in proc.stdout, proc.stdout
    for i in range(3):
        assert complete_image(str(tmp_path / f"r_{i:04d}.png"), (32, 18))


# ---------------------------------------------------------------- encode
def _frames(folder: Path, numbers, size=(32, 18)) -> str:
    for i in numbers:
        Image.new("RGB", size, (10 * i, 80, 160)).save(folder / f"f_{i:04d}.png")
    return str(folder / "f_%04d.png")


def test_encode_names_a_gap_and_refuses_unless_allowed(tmp_path):
    pattern = _frames(tmp_path, [0, 1, 2, 3, 5, 6, 7])
    proc = cli("encode", pattern, "-o", tmp_path / "v.gif", "--fps", "10")
    assert_one_line_error(proc, contains=("1 of frames 0..7 missing", "f_0004.png", "--allow-gaps"))
    assert not (tmp_path / "v.gif").exists()
    proc = cli("encode", pattern, "-o", tmp_path / "v.gif", "--fps", "10", "--allow-gaps")
    assert proc.returncode == 0, proc.stderr
    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.n_frames == 7


def test_encode_reads_frames_from_a_read_only_folder(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    pattern = _frames(src, range(4))
    os.chmod(src, 0o555)
    try:
        if os.access(src, os.W_OK) and os.geteuid() != 0:
            pytest.skip("cannot make a read-only folder here")
        proc = cli("encode", pattern, "-o", tmp_path / "v.gif", "--fps", "10")
    finally:
        os.chmod(src, 0o755)
    assert proc.returncode == 0, proc.stderr
    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.n_frames == 4


@pytest.mark.parametrize("fps", ["60", "0.001"])
def test_a_gif_refuses_frame_rates_its_delays_cannot_hold(tmp_path, fps):
    pattern = _frames(tmp_path, range(2))
    proc = cli("encode", pattern, "-o", tmp_path / "v.gif", "--fps", fps)
    assert_one_line_error(proc, contains=("hundredths of a second", "to 50 fps"))
    proc = cli("capture", "-o", tmp_path / "c.gif", "--frames", "2", "--fps", fps, *S)
    assert_one_line_error(proc, contains=("hundredths of a second",))
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".gif") == []


def test_a_gif_at_50_fps_stores_two_hundredths(tmp_path):
    pattern = _frames(tmp_path, range(3))
    assert cli("encode", pattern, "-o", tmp_path / "v.gif", "--fps", "50").returncode == 0
    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.info["duration"] == 20


@pytest.mark.parametrize("pattern", ["f_{frame:c}.png", "f_{frame:x}.png", "f_{frame:b}.png"])
def test_a_frame_field_that_does_not_write_the_number_is_refused(tmp_path, pattern):
    proc = cli("capture", "-o", tmp_path / pattern, "--frames", "2", *S)
    assert_one_line_error(proc, contains=("bad sequence pattern", "digits"))


# ---------------------------------------------------------------- check-shaders stops when told
def _many_shaders(folder: Path, n: int) -> Path:
    folder.mkdir()
    for i in range(n):
        (folder / f"s{i}.frag").write_text(f"#version 450\nlayout(location = 0) out vec4 c;\nvoid main() {{ c = vec4({i}.0); }}\n")
    return folder


@pytest.mark.parametrize(
    "sig,status,word,chain",
    [
        (signal.SIGTERM, 143, "terminated", "system"),
        (signal.SIGINT, 130, "interrupted", "system"),
        (signal.SIGHUP, 129, "hung up", "system"),
        (signal.SIGTERM, 143, "terminated", "cmeel"),
    ],
)
def test_check_shaders_stops_within_a_second_and_reports_what_it_had(tmp_path, sig, status, word, chain):
    """The system toolchain runs a glslangValidator a file, which the signal must not leave
    running; the library one (the default where installed) compiles in threads of the process,
    some 5 ms a file here: more files, so that the signal comes before the end."""
    if chain == "cmeel" and __import__("vkclouds.shadercheck.toolchain", fromlist=["prefix"]).prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    count = 400 if chain == "system" else 3000
    tree = _many_shaders(tmp_path / "tree", count)
    args = ["check-shaders", "--no-cache", "--no-device", "--toolchain", chain, "-j", "2", "--format", "json", str(tree)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    time.sleep(3.0)
    assert proc.poll() is None, proc.communicate()
    t0 = time.perf_counter()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    took = time.perf_counter() - t0
    assert proc.returncode == status, err
    assert took < 1.0, took
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1] == f"vkclouds: {word}", err
    assert lines[0].startswith("check-shaders: INTERRUPTED after "), err
    report = json.loads(out)
    assert 0 < len(report["files"]) < count, len(report["files"])
    leftover = subprocess.run(["pgrep", "-f", str(tree)], capture_output=True, text=True).stdout.split()
    assert leftover == [], "a glslangValidator of the run is still running"


def test_check_shaders_reports_an_unreadable_file_and_goes_on(tmp_path):
    tree = _many_shaders(tmp_path / "tree", 3)
    (tree / "bad.frag").symlink_to("/proc/self/mem")  # any read of it is an I/O error, even for root
    proc = cli("check-shaders", "--no-device", str(tree))
    assert proc.returncode == 1, proc.stderr
    assert "bad.frag:1: error: cannot read it" in proc.stdout, proc.stdout
    assert "FAIL, 1 of 4 shader(s)" in proc.stdout, proc.stdout


def test_check_shaders_treats_a_damaged_cache_entry_as_a_miss(tmp_path):
    tree = _many_shaders(tmp_path / "tree", 2)
    cache = tmp_path / "cache"
    env = {"VKCLOUDS_CACHE_DIR": str(cache)}
    assert cli("check-shaders", "--no-device", str(tree), env=env).returncode == 0
    entries = sorted(cache.rglob("*.json"))
    assert len(entries) == 2
    entries[0].write_text("{}")
    entries[1].write_text(json.dumps({"diagnostics": [], "spirv": "not base64!", "not_checked": None}))
    for _ in range(2):  # the damaged entries are written anew
        proc = cli("check-shaders", "--no-device", str(tree), env=env)
        assert proc.returncode == 0 and "OK, all 2 shader(s)" in proc.stdout, (proc.stdout, proc.stderr)
    assert "from the cache" in proc.stdout
    assert not list(cache.rglob(".tmp-*"))


def test_check_shaders_refuses_a_huge_variants_matrix_before_materialising_it(tmp_path):
    tree = _many_shaders(tmp_path / "tree", 1)
    values = ", ".join(str(i) for i in range(100))
    cfg = tmp_path / "cs.toml"
    cfg.write_text('[variants."*.frag"]\n' + "".join(f"V{k} = [{values}]\n" for k in range(4)))
    t0 = time.perf_counter()
    proc = cli("check-shaders", "--no-device", "--config", cfg, str(tree))
    assert time.perf_counter() - t0 < 20
    assert_one_line_error(proc, contains=("100,000,000 combinations", "at most 4,096"))


# ---------------------------------------------------------------- the temp-file sweep is ours alone
def test_the_sweep_leaves_other_programs_temp_files(tmp_path):
    theirs = tmp_path / ".report.docx.Ab3dE5g7.tmp"
    ours = tmp_path / ".c.png.0a1b2c3d.vkclouds-tmp"
    for p in (theirs, ours):
        p.write_bytes(b"x")
        os.utime(p, (time.time() - 7200, time.time() - 7200))
    assert cli("capture", "-o", tmp_path / "c.png", *S).returncode == 0
    assert theirs.exists() and not ours.exists()


# ---------------------------------------------------------------- full disks, replaced files
@pytest.fixture
def tiny_disk(tmp_path):
    """A 32 KB tmpfs."""
    yield from small_tmpfs(tmp_path, "32k")


BIG = ["--width", "256", "--height", "256", "--msaa", "1"]


@pytest.mark.parametrize(
    "args",
    [
        ["capture", "-o", "{d}/a.exr", *BIG],
        ["capture", "-o", "{d}/a.tif", *BIG],
        ["capture", "--aov", "depth,mask", "-o", "{d}/b.exr", *BIG],
        ["capture", "--panorama", "-o", "{d}/p.exr", "--width", "512", "--msaa", "1"],
        ["noise", "-o", "{d}/n.exr", "--size", "64"],
    ],
)
def test_a_full_disk_is_one_line_and_leaves_nothing(tiny_disk, args):
    """EXR (stills, render passes, panoramas, noise atlases) and TIFF on a full disk: the usual
    one line, exit 2, no libtiff lines, nothing left."""
    proc = cli(*[a.format(d=tiny_disk) for a in args])
    assert_one_line_error(proc, 2, ["No space left on device"])
    assert "TIFF" not in proc.stderr and "internal error" not in proc.stderr
    assert list(tiny_disk.iterdir()) == []


def test_a_replaced_file_keeps_its_mode(tmp_path):
    out = tmp_path / "c.png"
    out.write_bytes(b"old")
    os.chmod(out, 0o444)
    assert cli("capture", "-o", out, *S).returncode == 0
    assert (out.stat().st_mode & 0o777) == 0o444
    with Image.open(out) as img:
        assert img.size == (32, 18)


def test_a_bad_validation_setting_is_named(tmp_path):
    proc = cli("capture", "-o", tmp_path / "c.png", *S, env={"VKCLOUDS_VALIDATION": "banana"})
    assert_one_line_error(proc, contains=("VKCLOUDS_VALIDATION='banana'",))


def test_a_usage_error_names_the_program_once():
    proc = cli("capture", "--width", "oops", "-o", "x.png")
    line = assert_one_line_error(proc)
    assert line.count("vkclouds") == 2 and line.startswith("vkclouds: error: capture: "), line  # (and "see 'vkclouds capture --help'")


def test_view_without_a_reachable_display_is_one_line():
    proc = cli("view", "--frames", "1", env={"DISPLAY": ":97", "WAYLAND_DISPLAY": ""})
    assert_one_line_error(proc, contains=("no display",))


# ---------------------------------------------------------------- the low ones
@pytest.mark.parametrize(
    "args,contains",
    [
        (["--panorama", "--width", "1", "-o", "{d}/p.png"], "--width must be at least 2"),
        (["--panorama", "-o", "{d}/p_{{face}}.png", "--width", "64"], "{face} names a cube map's six"),
        (["--cubemap", "-o", "{d}/c_%04d.ktx2", "--width", "16"], "holds a frame number"),
        (["--cubemap", "-o", "{d}/c_{{face}}_{{frame}}.png", "--width", "16"], "holds a frame number"),
    ],
)
def test_skybox_names_that_cannot_mean_what_they_say(tmp_path, args, contains):
    proc = cli("capture", *[a.format(d=tmp_path) for a in args])
    assert_one_line_error(proc, contains=(contains,))
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []


@pytest.mark.parametrize("define", ["=1", "A B=1", "1A=2", ""])
def test_check_shaders_refuses_a_define_without_a_name(tmp_path, define):
    tree = _many_shaders(tmp_path / "tree", 1)
    assert_one_line_error(cli("check-shaders", "--no-device", "-D", define, tree), contains=("a macro's name",))


def test_check_shaders_names_odd_files_on_one_line_and_links_that_lead_nowhere(tmp_path):
    tree = _many_shaders(tmp_path / "tree", 1)
    bad = "#version 450\nvoid main() { x = 1; }\n"
    (tree / "new\nline.frag").write_text(bad)
    (tree / "a b#%.frag").write_text(bad)
    (tree / "dangling.frag").symlink_to(tmp_path / "nowhere")
    (tree / "loop1.frag").symlink_to(tree / "loop2.frag")
    (tree / "loop2.frag").symlink_to(tree / "loop1.frag")
    proc = cli("check-shaders", "--no-device", tree)
    assert proc.returncode == 1
    lines = proc.stdout.split("\n")  # (not splitlines: it would split at the other line breaks Unicode has)
    assert any(ln.endswith("new\\nline.frag:2: error: 'x' : undeclared identifier") for ln in lines), lines
    assert any(ln.endswith("a b#%.frag:2: error: 'x' : undeclared identifier") for ln in lines), lines
    assert "skipped 3 symbolic link(s) that lead nowhere or in a loop" in proc.stderr
    sarif = cli("check-shaders", "--no-device", "--format", "sarif", tree, cwd=tmp_path)
    uris = {
        loc["physicalLocation"]["artifactLocation"]["uri"]
        for run in json.loads(sarif.stdout)["runs"]
        for r in run["results"]
        for loc in r["locations"]
    }
    assert "tree/a%20b%23%25.frag" in uris and "tree/new%0Aline.frag" in uris, uris


def test_an_error_in_an_included_file_names_the_shader(tmp_path):
    tree = tmp_path / "tree"
    (tree / "include").mkdir(parents=True)
    (tree / "include" / "common.glsl").write_text("float f() { return y; }\n")
    (tree / "cyc.frag").write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "common.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(f()); }\n"
    )
    proc = cli("check-shaders", "--no-device", tree)
    assert proc.returncode == 1
    assert "common.glsl:1: error: 'y' : undeclared identifier (in a file included from cyc.frag)" in proc.stdout, proc.stdout


# ---------------------------------------------------------------- multi-file outputs: all or nothing
def test_an_atlas_is_not_left_without_its_sidecar(tmp_path):
    """The sidecar cannot be written (a folder is where it should go): no atlas either, and an
    old sidecar of another export is not overwritten or orphaned."""
    (tmp_path / "w.raw.json").mkdir()
    proc = cli("noise", "-o", tmp_path / "w.raw", "--size", "16", "--supersample", "1")
    assert_one_line_error(proc, 2, ["w.raw.json"])
    assert not (tmp_path / "w.raw").exists()
    # two exports of one name, two sidecars
    assert cli("noise", "-o", tmp_path / "w.png", "--size", "16", "--supersample", "1").returncode == 0
    assert cli("noise", "-o", tmp_path / "w.exr", "--size", "16", "--supersample", "1").returncode == 0
    assert json.loads((tmp_path / "w.png.json").read_text())["bits"] in (8, 16)
    assert json.loads((tmp_path / "w.exr.json").read_text())["sample"] == "half float"


def test_a_preview_is_never_the_volume_itself(tmp_path):
    for preview in ("w.png", "./w.png"):
        proc = cli("noise", "-o", tmp_path / "w.png", "--size", "16", "--supersample", "1", "--preview", preview, cwd=tmp_path)
        assert_one_line_error(proc, 2, ["--preview", "another name"])
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []


def test_a_cube_map_is_six_faces_or_none(tiny_disk):
    proc = cli("capture", "--cubemap", "-o", tiny_disk / "sky_{face}.png", "--width", "64", "--msaa", "1")
    assert_one_line_error(proc, 2, ["No space left on device"])
    assert list(tiny_disk.iterdir()) == []


# ---------------------------------------------------------------- memory, estimated up front
@pytest.mark.parametrize(
    "args,what",
    [
        (["--panorama", "--width", "16384"], "a 16384x8192 panorama needs about"),
        (["--cubemap", "--width", "16384"], "a cube map of 6 faces of 16384x16384 needs about"),
    ],
)
def test_a_skybox_the_host_cannot_hold_is_refused_with_the_figure(tmp_path, args, what):
    from vkclouds import hostmem

    need = hostmem.BASE + (hostmem.panorama_bytes(16384) if "--panorama" in args else hostmem.cube_bytes(16384))
    have = hostmem.available_bytes()
    if have is None or have >= need:
        pytest.skip(f"this host has {have} bytes available, enough for the largest skybox ({need})")
    t0 = time.perf_counter()
    proc = cli("capture", *args, "-o", tmp_path / ("s.ktx2" if "--cubemap" in args else "s.png"))
    assert_one_line_error(proc, 2, [what, "GB of memory at its peak", "available", "smaller --width"])
    assert time.perf_counter() - t0 < 20  # before any work
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []


def test_the_check_shaders_cache_leaves_no_temp_file_on_a_full_disk(tiny_disk, tmp_path):
    from vkclouds.shadercheck import check as checkshaders

    filler = tiny_disk / "filler"
    with open(filler, "wb", buffering=0) as f:  # fill the disk
        with pytest.raises(OSError):
            while True:
                f.write(b"x" * 4096)
    checkshaders._cache_put_raw(tiny_disk / "cache", "ab" + "0" * 62, {"problems": ["x" * 100000]})
    assert [p.name for p in tiny_disk.rglob("*") if p.name.startswith(".tmp-")] == []


@pytest.mark.parametrize("command", [("capture", "-o", "out.png"), ("noise", "-o", "n.npy"), ("bench", "render", "--frames", "2")])
def test_without_the_vulkan_loader_a_command_says_so_in_one_line(tmp_path, command):
    """The bindings fail to load libvulkan.so.1 (a `vulkan` that raises as theirs does, first on
    the path): importing vkclouds must not touch them, and the command names what to install."""
    fake = tmp_path / "site" / "vulkan"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise OSError(\"cannot load library 'libvulkan.so.1'\")\n")
    path = os.pathsep.join(p for p in (str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")) if p)
    proc = run_cli(*command, env={"PYTHONPATH": path}, cwd=tmp_path)  # a fresh interpreter: the fake bindings first on its path
    assert_one_line_error(proc, contains=("libvulkan.so.1 not found", "apt-get install libvulkan1"))
    assert not list(tmp_path.glob("out.png*")) and not list(tmp_path.glob("n.npy*"))


# ---------------------------------------------------------------- held in the fourth probe: kept as tests
def test_hdr_outputs_clamp_to_half_float_max(tmp_path):
    """An exposure that pushes the picture past half float's range: the .exr holds 65504 at most,
    never inf (an engine would bloom the whole frame from one inf texel)."""
    import OpenEXR

    proc = cli("capture", "-o", tmp_path / "hot.exr", "--width", "64", "--height", "36", "--set", "light.exposure=20")
    assert proc.returncode == 0, proc.stderr
    rgb = np.asarray(OpenEXR.File(str(tmp_path / "hot.exr")).channels()["RGB"].pixels)
    assert rgb.dtype == np.float16 and np.isfinite(rgb).all()
    assert float(rgb.max()) == 65504.0


def test_two_writers_to_one_path_leave_one_whole_file(tmp_path):
    """Two captures of different pictures to one path at once: the file is one of them whole
    (atomic renames), and no temp file is left beside it."""
    out = tmp_path / "one.png"
    args = [sys.executable, "-m", "vkclouds", "capture", "-o", str(out), "--width", "96", "--height", "54"]
    procs = [subprocess.Popen([*args, "--time", str(t)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for t in (0, 30)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    with Image.open(out) as im:
        im.load()
        assert im.size == (96, 54)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == ["one.png"]


def test_a_noise_cache_shared_by_processes_survives_one_killed(tmp_path):
    """Three processes make the same noise volume into one cache, one of them SIGKILLed part way:
    the other two finish, and a later run reads the cache to the same bytes as a run without it."""
    env = {**os.environ, "VKCLOUDS_CACHE_DIR": str(tmp_path / "cache")}
    args = ["noise", "--size", "256"]  # seconds of work on lavapipe: the kill lands in it
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "vkclouds", *args, "-o", str(tmp_path / f"v{i}.npy")], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for i in range(3)
    ]
    time.sleep(2.0)
    procs[0].kill()
    for p in procs[1:]:
        _, err = p.communicate(timeout=180)
        assert p.returncode == 0, err
    procs[0].communicate(timeout=30)
    assert procs[0].returncode == -signal.SIGKILL
    again = subprocess.run([sys.executable, "-m", "vkclouds", *args, "-o", str(tmp_path / "again.npy")], env=env, capture_output=True, timeout=120)
    fresh = subprocess.run(
        [sys.executable, "-m", "vkclouds", *args, "--no-cache", "-o", str(tmp_path / "fresh.npy")], env=env, capture_output=True, timeout=120
    )
    assert again.returncode == 0 and fresh.returncode == 0, (again.stderr, fresh.stderr)
    assert np.array_equal(np.load(tmp_path / "again.npy"), np.load(tmp_path / "fresh.npy"))
    assert np.array_equal(np.load(tmp_path / "v1.npy"), np.load(tmp_path / "fresh.npy"))


@pytest.mark.parametrize("toolchain", ["system", "cmeel"])
def test_check_shaders_takes_ten_thousand_includes(tmp_path, toolchain):
    """A shader of 10,000 guarded includes compiles under both toolchains, in one run."""
    from vkclouds.shadercheck.toolchain import prefix

    if toolchain == "cmeel" and prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    (tmp_path / "inc").mkdir()
    lines = ["#version 450", "#extension GL_GOOGLE_include_directive : require"]
    for i in range(10_000):
        (tmp_path / "inc" / f"h{i}.glsl").write_text(f"#ifndef H{i}\n#define H{i}\nconst float k{i} = {i}.0;\n#endif\n")
        lines.append(f'#include "inc/h{i}.glsl"')
    (tmp_path / "many.frag").write_text("\n".join([*lines, "layout(location = 0) out vec4 c;", "void main() { c = vec4(k9999); }", ""]))
    proc = cli("check-shaders", "--no-device", "--no-cache", "--toolchain", toolchain, tmp_path / "many.frag")
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "OK, all 1 shader(s)" in proc.stdout


@pytest.mark.parametrize("name", ["cut.glb", "cut.gltf", "cut.obj"])
def test_meshes_truncated_files_are_one_line(tmp_path, name):
    """A mesh file cut in half (a download that stopped): one line, exit 2."""
    import trimesh

    whole = tmp_path / f"whole{Path(name).suffix}"
    trimesh.creation.icosphere(subdivisions=3).export(whole)
    data = whole.read_bytes()
    (tmp_path / name).write_bytes(data[: len(data) // 2])
    (tmp_path / "p.toml").write_text(f'[[objects]]\nkind = "mesh"\npath = "{name}"\n')
    proc = cli("capture", "--preset", tmp_path / "p.toml", "--width", "32", "--height", "18", "-o", tmp_path / "out.png")
    assert_one_line_error(proc, 2, [name])
