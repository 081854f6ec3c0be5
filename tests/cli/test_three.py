"""three.js in a real browser (Debian's Chromium, headless): `vkclouds preview`'s page loads each
export as a three.js user would, and the tests read the canvas's pixels back: the sun where
--convention three puts it (panoramas, six faces, KTX2 cube maps as real cube maps), a baked
glTF's animation playing frames 0 to N-1 in its loop, a noise volume's slice. three.js comes from
the npm registry when the tests run (never committed). Skipped, with the reason, where Chromium
or npm is missing (CI installs both)."""

from __future__ import annotations

import base64
import html
import io
import json
import os
import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pytest
from PIL import Image
from support import assert_one_line_error, cli

from vkclouds import preview

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt install chromium)")
SIZE = 256  # the page's canvas in capture mode


@pytest.fixture(scope="session")
def three_dir():
    """The npm package three at the version the page names, installed once into a cache."""
    if shutil.which("npm") is None:
        pytest.skip("npm is not installed (apt install npm): three.js comes from the npm registry")
    cache = Path(os.environ.get("VKCLOUDS_TEST_CACHE", Path.home() / ".cache" / "vkclouds-tests")) / f"three-{preview.THREE_VERSION}"
    pkg = cache / "node_modules" / "three"
    if not (pkg / "build" / "three.module.js").is_file():
        cache.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run(
            ["npm", "install", "--prefix", str(cache), "--no-audit", "--no-fund", "--no-save", f"three@{preview.THREE_VERSION}"],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
    return pkg


def captures(tmp_path, three_dir, names, views) -> list[np.ndarray]:
    """The page, served with ``names``, renders ``views`` ({file, look | time | z}) in Chromium:
    each canvas's pixels as [SIZE, SIZE, 3] ints."""
    items = [preview.classify(str(n)) for n in names]
    with preview.PreviewServer(items, str(three_dir)) as server:
        url = server.url + "?capture=" + quote(json.dumps(views))
        proc = subprocess.run(
            [
                CHROMIUM,
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={tmp_path / 'chromium'}",
                "--virtual-time-budget=120000",
                "--dump-dom",
                url,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
    m = re.search(r'<pre id="vkclouds-result"[^>]*>(.*?)</pre>', proc.stdout, re.S)
    assert m and m.group(1).strip(), (proc.stdout[-2000:], proc.stderr[-2000:])
    result = json.loads(html.unescape(m.group(1)))
    assert result["ok"], result.get("error")
    assert result["revision"] == preview.THREE_VERSION.split(".")[1]
    return [np.asarray(Image.open(io.BytesIO(base64.b64decode(u.split(",", 1)[1]))).convert("RGB")).astype(int) for u in result["images"]]


def sun_ours() -> list[float]:
    el, az = np.radians((30.0, -60.0))  # the default light: elevation, azimuth from -z, positive right
    return [float(np.sin(az) * np.cos(el)), float(np.sin(el)), float(-np.cos(az) * np.cos(el))]


def sun_at(img: np.ndarray, r: int = 8) -> np.ndarray:
    """The centre (column, row) of the brightest disc: the saturated pixels near the brightest
    (2r + 1)-square mean, so that white clouds at the horizon, as saturated, do not count."""
    lum = img.sum(axis=2).astype(np.float64)
    c = np.pad(lum, r + 1, mode="edge").cumsum(0).cumsum(1)
    k = 2 * r + 1
    box = c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
    y, x = np.unravel_index(np.argmax(box), box.shape)
    rows, cols = np.nonzero(lum >= lum.max() - 3)
    near = (np.abs(rows - y) <= 3 * r) & (np.abs(cols - x) <= 3 * r)
    return np.array([cols[near].mean() + 0.5, rows[near].mean() + 0.5])


def test_three_js_sees_the_sun_where_convention_three_puts_it(tmp_path, three_dir):
    common = ["--msaa", "1", "--set", "light.sun_size=2"]
    made = {
        "pano.png": ["--panorama", "--width", "256", "--convention", "three"],
        "pano.hdr": ["--panorama", "--width", "256", "--convention", "three"],
        "sky_{face}.png": ["--cubemap", "--width", "64", "--convention", "three"],
        "cube.ktx2": ["--cubemap", "--width", "64", "--convention", "three"],
        "cube_bc7.ktx2": ["--cubemap", "--width", "64", "--convention", "three", "--compress", "bc7"],
        "pano_vulkan.png": ["--panorama", "--width", "256"],  # the control: the default convention is not three.js's
    }
    for name, args in made.items():
        proc = cli("capture", "-o", tmp_path / name, *args, *common)
        assert proc.returncode == 0, proc.stderr
        if name == "cube.ktx2":  # an uncompressed KTX2 cube map: the export says what to give three.js
            assert "vkclouds: note: three.js's KTX2Loader reads an uncompressed KTX2 cube map as a 2D texture" in proc.stderr
        if name == "cube_bc7.ktx2":
            assert "KTX2Loader" not in proc.stderr
    names = [tmp_path / n for n in made]
    views = [{"file": i, "look": sun_ours()} for i in range(len(names))]
    images = captures(tmp_path, three_dir, names, views)
    centre = np.array([SIZE / 2, SIZE / 2])
    for name, img in zip(made, images, strict=True):
        off = np.linalg.norm(sun_at(img) - centre)
        if name == "pano_vulkan.png":
            assert off > 20, (name, sun_at(img))
        else:
            assert off < 3.0, (name, sun_at(img))
            assert img.std() > 10  # a sky, not a blank canvas


def test_three_js_plays_every_frame_of_a_baked_loop(tmp_path, three_dir):
    frames, fps = 4, 8
    glb = tmp_path / "puff.glb"
    proc = cli("bake-mesh", "puff", "-o", glb, "--frames", frames, "--fps", fps, "--edge", "1", "--time", "3", "--set", "clouds.displacement=40")
    assert proc.returncode == 0, proc.stderr
    views = [{"file": 0, "time": (k + 0.5) / fps} for k in range(2 * frames)]
    images = captures(tmp_path, three_dir, [glb], views)
    for k in range(frames):
        assert np.array_equal(images[k], images[k + frames]), k  # the second turn shows the same frames
    for j in range(frames):
        for k in range(j + 1, frames):
            assert np.abs(images[j] - images[k]).mean() > 0.05, (j, k)  # and each frame is its own, the last one too


def test_three_js_reads_a_noise_volume_slice(tmp_path, three_dir):
    out = tmp_path / "w.ktx2"
    assert cli("noise", "-o", out, "--size", "32", "--cells", "4", "--supersample", "1", "--format", "r8").returncode == 0
    assert cli("noise", "-o", tmp_path / "w.npy", "--size", "32", "--cells", "4", "--supersample", "1", "--format", "r8").returncode == 0
    vol = np.load(tmp_path / "w.npy")  # [z, y, x] uint8
    (img,) = captures(tmp_path, three_dir, [out], [{"file": 0, "z": 5.5 / 32}])
    # the page draws slice z across the canvas, y down, nearest texels: 8 x 8 pixels a texel
    want = np.repeat(np.repeat(vol[5], SIZE // 32, axis=0), SIZE // 32, axis=1)
    got = img[..., 0]
    assert np.abs(got - want).max() <= 1, np.abs(got - want).max()


@pytest.mark.parametrize(
    "name,make,words",
    [
        ("missing.glb", None, ["cannot preview", "no such file"]),
        ("notes.txt", b"hello", ["is not a file the page shows"]),
        ("square.png", "square", ["is not an equirectangular panorama (2:1)"]),
        (
            "w.ktx2",
            ["noise", "--size", "16", "--cells", "2", "--supersample", "1", "--format", "r8", "--compress", "bc4"],
            ["Unsupported pixelDepth"],
        ),
        ("c.dds", ["capture", "--cubemap", "--width", "16", "--msaa", "1"], ["DDSLoader"]),
    ],
)
def test_preview_refuses_what_it_cannot_show(tmp_path, name, make, words):
    path = tmp_path / name
    if isinstance(make, bytes):
        path.write_bytes(make)
    elif make == "square":
        Image.new("RGB", (64, 64)).save(path)
    elif make is not None:
        proc = cli(make[0], "-o", path, *make[1:])
        assert proc.returncode == 0, proc.stderr
        if name == "w.ktx2":
            assert "vkclouds: note: three.js's KTX2Loader refuses compressed 3D textures" in proc.stderr
    assert_one_line_error(cli("preview", "--no-browser", path), 2, words)


def test_preview_serves_the_page_and_the_files_until_interrupted(tmp_path):
    """`vkclouds preview` as a user runs it: the address on stdout, the page naming each file
    with its note, the files' bytes, three.js from the CDN at the version it names; Ctrl-C ends it."""
    import signal
    import sys
    import time
    import urllib.request

    cube = tmp_path / "sky.ktx2"
    proc = cli("capture", "--cubemap", "-o", cube, "--width", "16", "--msaa", "1")
    assert proc.returncode == 0, proc.stderr
    server = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "preview", "--no-browser", str(cube)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        line = server.stdout.readline()
        m = re.search(r"at (http://127\.0\.0\.1:\d+/)", line)
        assert m, line + server.stderr.read()
        page = urllib.request.urlopen(m.group(1), timeout=30).read().decode()
        assert f"https://cdn.jsdelivr.net/npm/three@{preview.THREE_VERSION}/build/three.module.js" in page
        files = json.loads(re.search(r"window.VKCLOUDS_FILES = (.*?);</script>", page).group(1))
        assert [(f["name"], f["kind"]) for f in files] == [("sky.ktx2", "ktx2-cube")] and "first face" in files[0]["notes"][0]
        assert urllib.request.urlopen(m.group(1).rstrip("/") + files[0]["url"], timeout=30).read() == cube.read_bytes()
        assert "first face" in server.stdout.readline()  # the note, on the terminal too
        time.sleep(0.2)
        server.send_signal(signal.SIGINT)
        assert server.wait(timeout=30) in (0, 130)
    finally:
        server.kill()


def test_preview_three_must_be_the_npm_package(tmp_path):
    pano = tmp_path / "p.png"
    Image.new("RGB", (64, 32)).save(pano)
    proc = cli("preview", "--no-browser", "--three", tmp_path, pano)
    assert_one_line_error(proc, 2, ["--three", "no build/three.module.js there"])
