"""Reliability, third round: resumed sequences that trust only whole frames, encode's gaps,
a Renderer shared by threads, check-shaders stopping when told, damaged caches."""

from __future__ import annotations

import numpy as np
import pytest


def test_sigterm_during_a_cube_map_leaves_no_faces(tmp_path, monkeypatch):
    """(the faces are written one by one: a SIGTERM between two leaves none of them)"""
    from vkclouds import jobs as capture

    written = []
    real = capture.write_image

    def slow(path, img):
        real(path, img)
        written.append(path)
        if len(written) == 3:
            raise KeyboardInterrupt  # what SIGTERM/Ctrl-C become in the CLI

    faces = [(name, np.zeros((4, 4, 3), np.uint8)) for name in capture.CUBE_NAMES]
    monkeypatch.setattr(capture, "write_image", slow)  # the job's own name for it
    with pytest.raises(KeyboardInterrupt):
        capture.write_cube(str(tmp_path / "sky_{face}.png"), faces)
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []
    assert capture.write_cube(str(tmp_path / "sky_{face}.png"), faces) and len(list(tmp_path.glob("sky_*.png"))) == 6


def test_the_estimates_follow_the_measured_peaks():
    from vkclouds import hostmem
    from vkclouds.errors import DeviceLimitError

    # measured on lavapipe (RSS over the process's start): 4096-wide panorama +1.76 GB, 2048-wide
    # cube map +0.33 GB, a 256^3 r16f export with mips +0.13 GB; the estimates are above each
    assert 1.76e9 < hostmem.panorama_bytes(4096) < 2.5e9
    assert 0.33e9 < hostmem.cube_bytes(2048) < 0.5e9
    assert 0.13e9 < hostmem.volume_bytes(256, 2, True) < 0.4e9
    hostmem.check_fits(hostmem.panorama_bytes(4096), "a panorama", "smaller", available=8 << 30)
    with pytest.raises(DeviceLimitError, match=r"needs about 2\.2 GB of memory at its peak and this machine has 2\.0 GB available: smaller"):
        hostmem.check_fits(hostmem.panorama_bytes(4096), "a panorama", "smaller", available=2 << 30)


def test_the_include_cycle_hint_only_where_there_are_includes(tmp_path, monkeypatch):
    from vkclouds.shadercheck import tools as shadertools
    from vkclouds.shadercheck.tools import ToolRun

    src = tmp_path / "big.frag"
    src.write_text("#version 450\nvoid main() {}\n")
    monkeypatch.setattr(
        shadertools,
        "run_tool",
        lambda cmd, timeout_s=60: ToolRun(-1, "", "glslangValidator did not finish within 60 s (an #include cycle without include guards?)"),
    )
    (d,) = shadertools.compile_glsl(src, tmp_path / "o.spv")
    assert d.message == "glslangValidator did not finish within 60 s"
    src.write_text('#version 450\n#include "a.glsl"\nvoid main() {}\n')
    (d,) = shadertools.compile_glsl(src, tmp_path / "o.spv")
    assert "an #include cycle" in d.message
