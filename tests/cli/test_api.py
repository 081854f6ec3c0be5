"""The Python API (vkclouds/api.py): the same pixels and texels as the CLI, many frames on one
context, presets and parameters to inspect, and the CLI's error classes."""

from __future__ import annotations

import numpy as np
import pytest
from support import cli

import vkclouds
from vkclouds.errors import ConfigError


def test_render_equals_capture(tmp_path):
    from PIL import Image

    img = vkclouds.render(width=96, height=54, msaa=1, time=2.5, overrides={"clouds.displacement": 10.0, "light.sun_elevation": "20"})
    assert img.shape == (54, 96, 4) and img.dtype == np.uint8 and (img[..., 3] == 255).all()
    out = tmp_path / "c.png"
    proc = cli(
        "capture",
        "-o",
        out,
        "--width",
        "96",
        "--height",
        "54",
        "--msaa",
        "1",
        "--time",
        "2.5",
        "--set",
        "clouds.displacement=10",
        "--set",
        "light.sun_elevation=20",
    )
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(np.asarray(Image.open(out)), img[..., :3])


def test_noise_equals_the_cli(tmp_path):
    vol = vkclouds.noise(size=16, cells=(2, 4), supersample=2, seed=3, format="rgba8")
    assert vol.shape == (16, 16, 16, 2) and vol.dtype == np.uint8
    out = tmp_path / "n.npy"
    assert cli("noise", "-o", out, "--size", "16", "--cells", "2,4", "--supersample", "2", "--seed", "3", "--format", "rgba8").returncode == 0
    assert np.array_equal(np.load(out), vol)
    one = vkclouds.noise(size=16, cells=4, supersample=1, as_float=True)
    assert one.shape == (16, 16, 16) and one.dtype == np.float32
    from vkclouds.noise_params import NoiseParams  # the config layer's noise parameters

    assert NoiseParams().stored == "r16f"


def test_the_cli_renders_through_the_api(tmp_path, monkeypatch, capsys):
    """`vkclouds capture` stills and animations are vkclouds.api.Renderer frames, and a bad
    parameter is the same ConfigError, word for word, from either."""
    from vkclouds import api
    from vkclouds.cli import main

    times = []
    original = api.Renderer.render_config
    monkeypatch.setattr(api.Renderer, "render_config", lambda self, cfg, aovs=(): times.append(cfg.render.time) or original(self, cfg, aovs))
    small = ["--width", "32", "--height", "18", "--msaa", "1"]
    assert main(["capture", "-o", str(tmp_path / "a.png"), *small, "--time", "1.5"]) == 0
    assert times == [1.5]
    times.clear()
    assert main(["capture", "-o", str(tmp_path / "f_%02d.png"), *small, "--frames", "3", "--fps", "2"]) == 0
    assert times == [0.0, 0.5, 1.0]
    capsys.readouterr()
    assert main(["capture", "-o", str(tmp_path / "b.png"), *small, "--set", "clouds.displacment=3"]) == 2
    said = capsys.readouterr().err.strip()
    with pytest.raises(ConfigError) as err:
        vkclouds.render(width=32, height=18, overrides={"clouds.displacment": "3"})
    assert "did you mean clouds.displacement" in str(err.value) and str(err.value) in said, (said, str(err.value))


PRESET_RENDER = """[render]
width = 96
height = 54
msaa = 1
time = 2.5

[camera]
position = [3.0, 40.0, 2.0]
look_at = [0.0, 0.0, -60.0]
fov = 50.0
"""


def test_a_presets_render_and_camera_reach_the_picture(tmp_path):
    """capture --preset and vkclouds.render(preset=...): every [render] and [camera] key of the
    preset holds unless a flag or an argument is given (the CLI's flags and the API's arguments
    have no defaults of their own)."""
    from PIL import Image

    preset = tmp_path / "p.toml"
    preset.write_text(PRESET_RENDER)
    api = vkclouds.render(preset=str(preset))
    assert api.shape == (54, 96, 4)
    from vkclouds.config import Config

    explicit = vkclouds.render(
        preset=Config(), width=96, height=54, msaa=1, time=2.5, camera=(3, 40, 2), look_at=(0, 0, -60), overrides={"camera.fov": 50}
    )  # (a preset file starts from the schema's defaults)
    assert np.array_equal(api, explicit)
    assert not np.array_equal(api, vkclouds.render(preset=str(preset), time=0.0))  # the time is the preset's
    out = tmp_path / "c.png"
    proc = cli("capture", "--preset", preset, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "96x54, 1x MSAA, t = 2.5 s" in proc.stdout
    assert np.array_equal(np.asarray(Image.open(out)), api[..., :3])
    proc = cli("capture", "--preset", preset, "-o", out, "--height", "40", "--time", "1")
    assert proc.returncode == 0 and "96x40, 1x MSAA, t = 1 s" in proc.stdout, proc.stdout


def test_cube_faces_equal_the_cli_cubemap(tmp_path):
    """Renderer.cube_faces: the six faces `capture --cubemap` writes (the job is built on it), in
    Vulkan's order; a Renderer that is not square is refused with a one-line ConfigError."""
    from PIL import Image

    proc = cli("capture", "--cubemap", "-o", tmp_path / "sky_{face}.png", "--width", 24, "--msaa", 1, "--time", 1.5)
    assert proc.returncode == 0, proc.stderr
    with vkclouds.Renderer(width=24, height=24, msaa=1) as r:
        faces = r.cube_faces(time=1.5)
        with pytest.raises(ConfigError, match="fixed per Renderer"):
            r.cube_faces(overrides={"clouds.radius": 40})
    assert list(faces) == ["px", "nx", "py", "ny", "pz", "nz"]
    for name, img in faces.items():
        assert img.shape == (24, 24, 4) and img.dtype == np.uint8
        assert np.array_equal(img[..., :3], np.asarray(Image.open(tmp_path / f"sky_{name}.png"))), name
    assert not np.array_equal(faces["py"], faces["ny"])  # up is sky, down is the sea
    with vkclouds.Renderer(width=32, height=18, msaa=1) as r, pytest.raises(ConfigError, match="square") as e:
        r.cube_faces()
    assert "\n" not in str(e.value)
