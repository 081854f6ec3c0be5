"""Colour management (vkclouds/display.py, vkclouds/renderer/display.py): an OpenColorIO
display/view transform baked to a 3D LUT and applied on the GPU in the display pass, tested
against OCIO's own CPU processor on a ramp of colours; the default keeps today's pictures; a
preset can choose a view; a studio's config through --ocio-config or $OCIO; bad names are one
line each."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_one_line_error, cli
from support.display import ACES

ocio = pytest.importorskip("PyOpenColorIO")


def test_un_tone_mapped_is_todays_srgb(tmp_path):
    """The default (no view) is today's picture; OCIO's Un-tone-mapped sRGB view, through the
    LUT, gives the same picture within an 8-bit step."""
    from PIL import Image

    plain, managed = tmp_path / "a.png", tmp_path / "b.png"
    assert cli("capture", "-o", plain, "--width", 64, "--height", 36, "--msaa", 1).returncode == 0
    proc = cli("capture", "-o", managed, "--width", 64, "--height", 36, "--msaa", 1, "--view", "Un-tone-mapped")
    assert proc.returncode == 0 and "view Un-tone-mapped on sRGB - Display (ocio://default)" in proc.stdout, proc.stderr
    a, b = (np.asarray(Image.open(p)).astype(int) for p in (plain, managed))
    assert np.abs(a - b).max() <= 1


def test_a_preset_chooses_a_view_and_the_api_agrees(tmp_path):
    from PIL import Image

    import vkclouds

    preset = tmp_path / "p.toml"
    preset.write_text(f'[render]\nview = "{ACES}"\n')
    out = tmp_path / "a.png"
    assert cli("capture", "--preset", preset, "-o", out, "--width", 48, "--height", 27, "--msaa", 1).returncode == 0
    api = vkclouds.render(preset=str(preset), width=48, height=27, msaa=1)
    plain = vkclouds.render(width=48, height=27, msaa=1)
    png = np.asarray(Image.open(out))
    assert np.array_equal(api[..., :3], png) and np.abs(api.astype(int) - plain.astype(int)).mean() > 5  # ACES looks other


def test_a_studio_config_from_ocio_or_the_flag(tmp_path):
    cfg = ocio.Config.CreateFromFile("ocio://studio-config-latest")
    path = tmp_path / "studio.ocio"
    path.write_text(cfg.serialize())
    out = tmp_path / "a.png"
    proc = cli("capture", "-o", out, "--width", 16, "--height", 16, "--msaa", 1, "--view", ACES, env={"OCIO": str(path)})
    assert proc.returncode == 0 and str(path) in proc.stdout, proc.stderr
    proc = cli("capture", "-o", out, "--width", 16, "--height", 16, "--msaa", 1, "--view", ACES, "--ocio-config", path)
    assert proc.returncode == 0 and str(path) in proc.stdout, proc.stderr


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--view", "Filmic"], "has no view 'Filmic': choose from ACES 2.0 - SDR 100 nits (Rec.709), Un-tone-mapped"),
        (["--view", ACES, "--display", "CRT"], "has no display 'CRT': choose from sRGB - Display"),
        (["--display", "sRGB - Display"], "give --view too"),
        (["--view", ACES, "--ocio-config", "{tmp}/none.ocio"], "none.ocio: no such file"),
        (["--view", ACES, "--ocio-config", "{tmp}/bad.ocio"], "bad.ocio does not parse"),
    ],
)
def test_bad_views_are_one_line(tmp_path, args, contains):
    (tmp_path / "bad.ocio").write_text("ocio_profile_version: 2\nroles: [this is not\n")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = cli("capture", "-o", tmp_path / "a.png", "--width", 16, "--height", 16, *args)
    assert_one_line_error(proc, 2, [contains])
    assert not (tmp_path / "a.png").exists()
