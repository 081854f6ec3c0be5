"""Render passes for compositors (AOVs): linear depth, the geometric world normal and the mask,
from the CLI as one multi-layer OpenEXR and from the Python API as arrays."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_one_line_error, cli


def test_capture_writes_one_multi_layer_exr(tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    out = tmp_path / "frame.exr"
    # (the carpet: within its relief of the plane, 100 m below)
    same = ("--width", 96, "--height", 54, "--msaa", 1, "--camera", "0,100,0", "--pitch", "-89.9", "--set", "clouds.formations=0")
    proc = cli("capture", "--aov", "depth,normal,mask", "-o", out, *same)
    assert proc.returncode == 0, proc.stderr
    assert "with depth, normal, mask" in proc.stdout
    img = oiio.ImageInput.open(str(out))
    spec = img.spec()
    names = list(spec.channelnames)
    assert names[:3] == ["R", "G", "B"]
    assert set(names) == {"R", "G", "B", "depth.Z", "normal.X", "normal.Y", "normal.Z", "mask.sea", "mask.background", "mask.objects", "mask.sky"}
    px = img.read_image(format="float")
    img.close()
    ch = {n: px[..., i] for i, n in enumerate(names)}
    assert np.all(np.abs(ch["depth.Z"] - 100) < 20)
    sea = ch["mask.sea"] > 0.99
    assert np.all(ch["mask.sea"] + ch["mask.objects"] > 0.99) and sea.mean() > 0.9  # (the platform below the camera)
    assert np.all(ch["normal.Y"][sea] > 0)
    assert 0.2 < ch["R"].mean() < 1.0  # the beauty, in linear light
    png = tmp_path / "frame.png"
    assert cli("capture", "-o", png, *same).returncode == 0
    from PIL import Image

    srgb = np.asarray(Image.open(png), np.float64)[..., 0] / 255
    lin = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    assert np.abs(lin - ch["R"]).max() < 0.01


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--aov", "depth", "-o", "{d}/f.png"], "give -o NAME.exr"),
        (["--aov", "depth,fog", "-o", "{d}/f.exr"], "unknown AOV 'fog'"),
        (["--aov", ",", "-o", "{d}/f.exr"], "--aov wants a list"),
        (["--aov", "depth", "--frames", "3", "-o", "{d}/f.exr"], "--aov writes the render passes of a still"),
        (["--aov", "mask", "--cubemap", "-o", "{d}/f.exr"], "--aov writes the render passes of a still"),
    ],
)
def test_bad_aov_requests(tmp_path, args, contains):
    proc = cli("capture", *[a.format(d=tmp_path) for a in args], "--width", 32, "--height", 18)
    assert_one_line_error(proc, contains=(contains,))
    assert list(p.name for p in tmp_path.iterdir() if p.name != "cache") == []
