"""Batch renders spread over machines: shards of an image sequence (by flag, Slurm array or
Kubernetes Indexed Job), resuming, and `vkclouds encode` joining the frames."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from PIL import Image

from vkclouds.config import Config, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.jobs import BakeRequest, CaptureRequest, NoiseRequest
from vkclouds.noise_params import NoiseParams, to_float
from vkclouds.renderer.scene import Scene
from vkclouds.worley.reference import reference_volume


def test_slabs_cover_the_dispatch_once(ctx):
    from vkclouds.noise_params import NoiseParams
    from vkclouds.worley.volume import NoiseGenerator, slabs

    gen = NoiseGenerator(ctx, NoiseParams(size=40, cells=(2,), supersample=1))
    try:
        gz = gen.groups()[2]
        for parts in (1, 3, 7, 32, 1000):
            runs = slabs(gen, parts)
            assert runs[0][0] == 0 and sum(c for _, c in runs) == gz
            assert all(a + c == b for (a, c), (b, _) in zip(runs, runs[1:], strict=False))
    finally:
        gen.close()


def test_a_capture_request_is_the_cli_s_job_from_python(ctx, tmp_path):
    """jobs.CaptureRequest is what `vkclouds capture` maps its flags to: one validate() (every
    combination checked before any GPU work, in the CLI's words) and one run(), which a Python
    caller uses as the CLI does; the still it writes is the renderer's frame."""
    cfg = apply_overrides(Config(), ["render.width=64", "render.height=40", "render.msaa=1"]).validate()
    kinds = {
        CaptureRequest(cfg, "a.png").kind: "still",
        CaptureRequest(cfg, "a.mp4", frames=3).kind: "animation",
        CaptureRequest(cfg, "a.exr", aov="depth").kind: "aov",
        CaptureRequest(cfg, "a.ktx2", cubemap=True).kind: "cube",
        CaptureRequest(cfg, "a.ktx2", cubemap=True, duration=1.0).kind: "cube animation",
        CaptureRequest(cfg, "a.png", panorama=True, frames=2).kind: "panorama animation",
    }
    assert list(kinds) == list(kinds.values())
    for request, message in (
        (CaptureRequest(cfg, "a.png", mips=True), "--mips applies to cube maps"),
        (CaptureRequest(cfg, "a.png", convention="unity"), "--convention unity arranges a skybox"),
        (CaptureRequest(cfg, "a.png", aov="depth"), "--aov writes one multi-layer OpenEXR"),
        (CaptureRequest(cfg, "a.mp4", frames=2, duration=1.0), "give either --duration or --frames, not both"),
    ):
        with pytest.raises(ConfigError, match=message):
            request.validate().run(lambda: pytest.fail("a bad request opened a device"))
    out = tmp_path / "still.png"
    line = CaptureRequest(cfg, str(out)).validate().run(lambda: contextlib.nullcontext(ctx))
    assert line.startswith(f"{out}: 64x40, 1x MSAA")
    s = Scene.open(ctx, cfg)
    try:
        want = s.render(cfg)[..., :3]
    finally:
        s.close()
    assert np.array_equal(np.asarray(Image.open(out).convert("RGB")), want)


def test_the_noise_and_bake_requests_are_the_cli_s_jobs_from_python(ctx, tmp_path):
    """jobs.NoiseRequest and jobs.BakeRequest check what `vkclouds noise` and `bake-mesh` check,
    in the same words, before any GPU work; a noise request run in process writes the volume the
    generator makes (its numpy reference's texels)."""
    params = NoiseParams(size=16, cells=(4,), supersample=1)
    for request, message in (
        (NoiseRequest(params, str(tmp_path / "n.ktx2"), as_float=True), "--float applies to .npy"),
        (NoiseRequest(params, str(tmp_path / "n.png"), preview=str(tmp_path / "n.png")), "is the volume's own file"),
        (BakeRequest(Config(), "m.obj", str(tmp_path / "m.glb"), frames=0), "--frames must be at least 1"),
        (BakeRequest(Config(), "m.obj", str(tmp_path / "m.glb"), frames=1, sequence=True), "--sequence numbers one file a frame"),
    ):
        with pytest.raises(ConfigError, match=message):
            request.validate()
    out = tmp_path / "n.npy"
    lines = NoiseRequest(params, str(out), use_cache=False).validate().run(lambda fmt: contextlib.nullcontext(ctx))
    assert lines[0].startswith(f"{out}: 16x16x16 r16f, cells 4")
    got = to_float(np.load(out)).reshape(16, 16, 16)
    assert np.abs(got - reference_volume(params)[..., 0]).max() < 2e-3
