"""The optional dependencies (vkclouds/extras.py, pyproject.toml's extras): the base install runs
without them, and a command that needs a missing one fails in one line naming the extra, before
any GPU work and without writing a file."""

from __future__ import annotations

import subprocess
import sys

import pytest
from support import ROOT, assert_one_line_error

OPTIONAL = ("glfw", "imageio_ffmpeg", "sarif_om", "jschema_to_python", "etcpak", "quicktex", "zstandard", "PyOpenColorIO")


def run_without(modules, *args):
    """`vkclouds ARGS` in a Python where ``modules`` cannot be imported (as if not installed)."""
    code = f"import sys\nfor m in {list(modules)!r}: sys.modules[m] = None\nfrom vkclouds.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, cwd=ROOT)


def test_the_base_install_renders_without_them(tmp_path):
    """A still, a GIF and the noise need none of the extras."""
    for args in (
        ("capture", "-o", tmp_path / "a.png", "--width", 32, "--height", 18, "--msaa", 1),
        ("capture", "-o", tmp_path / "a.gif", "--width", 32, "--height", 18, "--msaa", 1, "--frames", 2),
        ("noise", "-o", tmp_path / "v.npy", "--size", 16, "--no-cache"),
    ):
        proc = run_without(OPTIONAL, *args)
        assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a.png").stat().st_size and (tmp_path / "a.gif").stat().st_size and (tmp_path / "v.npy").stat().st_size


@pytest.mark.parametrize(
    "missing, args, extra",
    [
        (("glfw",), ("view", "--frames", 1), "viewer"),
        (("imageio_ffmpeg",), ("capture", "-o", "{tmp}/a.mp4", "--width", 32, "--height", 18, "--frames", 2), "video"),
        (("imageio_ffmpeg",), ("encode", "{tmp}/f_%04d.png", "-o", "{tmp}/a.webm"), "video"),
        (("sarif_om",), ("check-shaders", "glsl/fma.comp", "--format", "sarif", "--no-device", "--no-cache"), "sarif"),
        (("jschema_to_python",), ("check-shaders", "glsl/fma.comp", "--format", "sarif", "--no-device", "--no-cache"), "sarif"),
        (("etcpak",), ("noise", "-o", "{tmp}/a.ktx2", "--size", 16, "--format", "rgba8", "--compress", "bc7"), "compress"),
        (("quicktex",), ("noise", "-o", "{tmp}/a.ktx2", "--size", 16, "--format", "r8", "--compress", "bc4"), "compress"),
        (("zstandard",), ("capture", "--cubemap", "-o", "{tmp}/a.ktx2", "--width", 16, "--compress", "zstd"), "compress"),
        (("PyOpenColorIO",), ("capture", "-o", "{tmp}/a.png", "--width", 16, "--height", 16, "--view", "Un-tone-mapped"), "ocio"),
    ],
    ids=["view", "video", "encode", "sarif-om", "jschema", "etcpak", "quicktex", "zstandard", "ocio"],
)
def test_a_missing_extra_is_one_line(tmp_path, missing, args, extra):
    from PIL import Image

    for i in range(2):  # frames for encode
        Image.new("RGB", (8, 8)).save(tmp_path / f"f_{i:04d}.png")
    args = [str(a).replace("{tmp}", str(tmp_path)) for a in args]
    proc = run_without(missing, *args)
    line = assert_one_line_error(proc, 2, (f"pip install 'vkclouds[{extra}]'", "not installed"))
    assert "Traceback" not in proc.stderr and proc.stdout == "", line
    assert not list(tmp_path.glob("a.*")) and not list(tmp_path.glob(".*tmp*"))  # nothing written, not even a temp file
