"""Fog beyond the mesh, background clouds, world objects and presets, on lavapipe."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_one_line_error, cli
from support.world import H, W, render

from vkclouds.config import apply_overrides
from vkclouds.presets import BUILTIN, load_preset


@pytest.mark.parametrize("name", BUILTIN)
def test_every_builtin_preset_renders(ctx, name, tmp_path):
    cfg = apply_overrides(load_preset(name), [f"render.width={W}", f"render.height={H}", "render.msaa=1"])
    img, _, _ = render(ctx, cfg)
    lum = img.astype(float) @ [0.2126, 0.7152, 0.0722]
    assert lum.std() > 8 and (15 if name == "night" else 40) < lum.mean() < 250  # a moonlit night is dark
    assert lum[-H // 3 :].std() > 4  # shaded clouds in the lower third
    # the CLI takes it too
    out = tmp_path / f"{name}.png"
    proc = cli("capture", "--preset", name, "-o", out, "--width", 64, "--height", 36, "--msaa", 1)
    assert proc.returncode == 0, proc.stderr


def test_presets_command_lists_them():
    proc = cli("presets")
    assert proc.returncode == 0
    lines = proc.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(BUILTIN) and all(len(ln.split()) > 3 for ln in lines)


@pytest.mark.parametrize(
    "text,contains",
    [
        ("[clouds]\ndisplacment = 3\n", ["preset", "unknown key 'clouds.displacment'", "did you mean clouds.displacement"]),
        ("[cloud]\ndisplacement = 3\n", ["unknown key 'cloud'", "did you mean clouds"]),
        ("[light]\nsun_elevation = 'high'\n", ["light.sun_elevation must be a number", "str"]),
        ("[light]\nsun_elevation = 120\n", ["light.sun_elevation must be a number from -90 to 90", "120"]),
        ("[camera]\nposition = [1, 2]\n", ["camera.position must be a list of 3 numbers"]),
        ("[[objects]]\nkind = 'pyramid'\n", ["objects[0].kind must be one of box, cylinder, sphere"]),
        ("[[objects]]\nkind = 'box'\ncolour = [1, 0, 0]\n", ["unknown key 'objects[0].colour'", "did you mean color"]),
        ("[clouds\n", ["not valid TOML"]),
    ],
)
def test_bad_presets_are_one_line(tmp_path, text, contains):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "x.png"
    assert_one_line_error(cli("capture", "--preset", p, "-o", out, "--width", 64, "--height", 36), 2, contains)
    assert not out.exists()


def test_unknown_preset_name(tmp_path):
    assert_one_line_error(cli("capture", "--preset", "sunsett", "-o", tmp_path / "x.png"), 2, ["neither a built-in", "did you mean sunset"])


def test_set_overrides_a_preset_and_presets_drive_noise(tmp_path):
    cfg = apply_overrides(load_preset("sunset"), ["light.sun_elevation=40"])
    assert cfg.light.sun_elevation == 40 and cfg.fog.color == load_preset("sunset").fog.color
    p = tmp_path / "n.toml"
    p.write_text("[noise]\nsize = 16\ncells = [2, 4]\nsupersample = 1\n")
    out = tmp_path / "n.npy"
    proc = cli("noise", "--preset", p, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert np.load(out).shape == (16, 16, 16, 2)
    proc = cli("noise", "--preset", p, "-o", out, "--size", "32")  # a flag wins over the preset
    assert np.load(out).shape == (32, 32, 32, 2)
