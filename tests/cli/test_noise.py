"""The Worley volume on lavapipe against the numpy reference: agreement, tiling, seeds, cache."""

from __future__ import annotations

import json
import subprocess

import numpy as np
from support import ROOT, assert_one_line_error, cli

from vkclouds.noise_params import NoiseParams
from vkclouds.worley.reference import reference_volume


def test_noise_cli_writes_npy_and_preview(tmp_path):
    out, prev = tmp_path / "w.npy", tmp_path / "w.png"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "4", "--supersample", "2", "--preview", prev)
    assert proc.returncode == 0, proc.stderr
    # the one format rule (noise.params.default_format): half floats, as the renderer and presets use
    assert "16x16x16 r16f" in proc.stdout and "8 sub-samples a voxel" in proc.stdout and "channel means 0." in proc.stdout
    a = np.load(out)
    assert a.shape == (16, 16, 16) and a.dtype == np.float16
    from PIL import Image

    img = np.asarray(Image.open(prev))
    assert img.shape[0] == 16 and img.shape[1] == 16 * 5 + 4 * 4 and img.std() > 10
    # multi-channel, float output
    out4 = tmp_path / "w4.npy"
    proc = cli("noise", "-o", out4, "--size", "16", "--cells", "2,4,8", "--supersample", "1", "--format", "rgba16f", "--float", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    b = np.load(out4)
    assert b.shape == (16, 16, 16, 3) and b.dtype == np.float32
    ref = reference_volume(NoiseParams(size=16, cells=(2, 4, 8), supersample=1, seed=3, format="rgba16f"))
    assert np.abs(b - ref).max() < 1e-3
    # the second run comes from the cache and gives the same bytes
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "4", "--supersample", "2")
    assert "from the cache" in proc.stdout
    np.testing.assert_array_equal(np.load(out), a)
    assert not list(tmp_path.glob(".*tmp"))  # no temp files left behind


def test_bench_json_is_consistent():
    proc = cli(
        "bench", "noise", "--size", "16", "--cells", "4", "--supersample", "2", "--repeats", "3", "--numpy-seconds", "0.3", "--no-command", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    for k in ("dispatch_s", "subsamples_per_s", "numpy_ratio", "fma_fraction", "fma_per_s"):
        assert r[k] > 0, k
    assert r["subsamples"] == 16**3 * 8 and len(r["dispatch_s_all"]) == 3
    assert abs(r["subsamples_per_s"] - r["subsamples"] / r["dispatch_s"]) < 1e-6 * r["subsamples_per_s"]
    assert abs(r["numpy_ratio"] - r["subsamples_per_s"] / r["numpy_subsamples_per_s"]) < 1e-6 * r["numpy_ratio"]
    assert abs(r["fma_fraction"] - r["subsamples_per_s"] / r["fma_per_s"]) < 1e-9
    # what was measured, on what: the commit of this checkout, the command, the host
    if (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        assert r["commit"].split("-")[0] == head
    else:
        assert r["commit"] is None  # not a checkout: no commit to name
    assert r["command"].startswith("vkclouds bench noise --size 16")
    assert "cores" in r["host"] and r["date"].endswith("Z")


def test_unknown_bench_target_is_usage_error():
    proc = cli("bench", "render-nonsense")
    assert proc.returncode == 2


def test_cli_atomic_write_no_partial_file(tmp_path):
    out = tmp_path / "x.npy"
    out.write_bytes(b"previous")
    assert_one_line_error(cli("noise", "-o", out, "--size", "16", "--cells", "40"), 2, ["noise.cells"])
    assert out.read_bytes() == b"previous"  # an earlier file is untouched by a failed run
