"""The cloud plane rendered on lavapipe: real pixels read back, validation strict."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import assert_one_line_error, cli


def test_capture_cli_writes_the_png(tmp_path):
    out = tmp_path / "c.png"
    proc = cli(
        "capture",
        "-o",
        out,
        "--width",
        "160",
        "--height",
        "90",
        "--time",
        "2",
        "--camera",
        "0,12,0",
        "--look-at",
        "0,4,-40",
        "--set",
        "clouds.displacement=12",
        "--msaa",
        "4",
    )
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    img = np.asarray(Image.open(out))
    assert img.shape == (90, 160, 3) and img[:10, :, 2].mean() > img[:10, :, 0].mean() + 20 and img[-20:].std() > 5
    assert not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--width", "0"], ["argument --width: must be an integer from 1 to"]),
        (["--set", "render.height=20000"], ["render.height must be an integer from 1 to", "maxImageDimension2D"]),
        (["--camera", "1,2"], ["--camera must be three comma-separated finite numbers"]),
        (["--camera", "a,b,c"], ["--camera must be three comma-separated finite numbers"]),
        (["--set", "clouds.displacment=3"], ["unknown key 'clouds.displacment'", "did you mean clouds.displacement"]),
        (["--set", "clouds.radius=1"], ["clouds.radius must be a number from 10 to 400"]),
        (["--set", "clouds.far_radius=20"], ["clouds.far_radius must be a number from 48 (clouds.radius) to 1e+05"]),
        (["--yaw", "10", "--look-at", "0,0,-1"], ["either --look-at or --yaw/--pitch"]),
    ],
)
def test_capture_bad_input(tmp_path, args, contains):
    out = tmp_path / "c.png"
    assert_one_line_error(cli("capture", "-o", out, *args), 2, contains)
    assert not out.exists()


def test_capture_unwritable_path(tmp_path):
    out = tmp_path / "missing" / "c.png"
    assert_one_line_error(cli("capture", "-o", out, "--width", "64", "--height", "36"), 2, ["does not exist"])
    assert not out.exists()
    target = Path("/proc/vkclouds-capture.png")
    assert_one_line_error(cli("capture", "-o", target, "--width", "64", "--height", "36"), 2, ["cannot write"])
    assert not target.exists()


def test_bench_render_json_is_consistent(ctx):
    import json

    proc = cli(
        "bench",
        "render",
        "--sizes",
        "160x90",
        "--msaa",
        "1,4",
        "--cameras",
        "default,worst,high,level",
        "--frames",
        "2",
        "--warmup",
        "1",
        "--no-command",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["device"].startswith(ctx.device_name) and len(r["entries"]) == 8
    for e in r["entries"]:
        if e["camera"] == "default":  # the rings against the plane alone, 1 km against 8 km
            assert abs(e["rings_ratio"] - e["frame_ms"] / e["rings_off_ms"]) < 1e-9
            assert abs(e["radius_ratio"] - e["radius_8km_ms"] / e["radius_1km_ms"]) < 1e-9
            assert e["ring_cells"] > 0
            # and the rings of 2 m cells against their own plane alone
            assert e["other_ring_cell"] == 2 and e["other_ring_cell_ms"] > 0 and e["other_rings_ratio"] > 0
        else:
            assert "rings_ratio" not in e and "other_rings_ratio" not in e
    for e in r["entries"]:
        for k in ("width", "height", "msaa", "camera", "fps", "frame_ms", "flat_ratio", "empty_pass_ms", "tess_eval_invocations", "primitives"):
            assert k in e, k
        assert abs(e["flat_ratio"] - e["frame_ms"] / e["flat_ms"]) < 1e-9
        assert abs(e["fps"] - 1000.0 / e["wall_ms"]) < 1e-6 * e["fps"]
        assert 0 < e["cpu_ms"] < e["wall_ms"]  # the CPU's part, without the wait for the GPU
        assert e["frame_ms"] > 0 and e["primitives"] > 0
        # the wall time with two frames in flight, against the GPU's time of a frame
        assert (
            e["in_flight"] == 2
            and e["in_flight_frame_ms"] > 0
            and abs(e["in_flight_fps"] - 1000.0 / e["in_flight_wall_ms"]) < 1e-6 * e["in_flight_fps"]
        )
        assert abs(e["wall_gpu_ratio"] - e["in_flight_wall_ms"] / e["frame_ms"]) < 1e-9
    assert {(e["msaa"], e["camera"]) for e in r["entries"]} == {(m, c) for m in (1, 4) for c in ("default", "worst", "high", "level")}
    bad = cli("bench", "render", "--sizes", "160by90")
    assert_one_line_error(bad, 2, ["--sizes wants WIDTHxHEIGHT"])


def test_capture_animations(tmp_path):
    from PIL import Image

    common = ["--width", "96", "--height", "54", "--msaa", "1", "--time", "5"]
    gif = tmp_path / "a.gif"
    proc = cli("capture", "-o", gif, "--frames", "4", "--fps", "2", *common)
    assert proc.returncode == 0, proc.stderr
    im = Image.open(gif)
    assert im.n_frames == 4
    frames = []
    for i in range(4):
        im.seek(i)
        frames.append(np.asarray(im.convert("RGB")).astype(int))
    assert np.abs(frames[0] - frames[3]).mean() > 0.5  # 1.5 s apart: the clouds moved
    mp4 = tmp_path / "a.mp4"
    proc = cli("capture", "-o", mp4, "--duration", "0.3", "--fps", "10", *common)
    assert proc.returncode == 0, proc.stderr
    import imageio.v2 as imageio

    video = [f for f in imageio.get_reader(str(mp4))]
    assert len(video) == 3 and video[0].shape == (54, 96, 3)
    proc = cli("capture", "-o", tmp_path / "s_%03d.png", "--frames", "3", *common)
    assert proc.returncode == 0, proc.stderr
    seq = sorted(p.name for p in tmp_path.glob("s_*.png"))
    assert seq == ["s_000.png", "s_001.png", "s_002.png"]
    # the still at t = 5 is the first frame of the sequence
    still = tmp_path / "still.png"
    cli("capture", "-o", still, *common)
    np.testing.assert_array_equal(np.asarray(Image.open(still)), np.asarray(Image.open(tmp_path / "s_000.png")))
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize(
    "args,contains",
    [
        (["-o", "a.bmp", "--frames", "2"], ["cannot write an animation to", ".gif"]),
        (["-o", "a.gif", "--frames", "0"], ["--frames: must be an integer from 1 to 100000"]),
        (["-o", "a.gif", "--frames", "2", "--fps", "0"], ["--fps: must be a number above 0"]),
        (["-o", "a.gif", "--duration", "1e5", "--fps", "240"], ["1 to 100000 frames"]),
    ],
)
def test_capture_animation_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith("a.") else a for a in args]
    assert_one_line_error(cli("capture", *args, "--width", "32", "--height", "18"), 2, contains)
    assert not list(tmp_path.iterdir())
