"""Memory stays flat. RSS is measured, not Python's counters: the driver's allocations (and
cffi's) are native, and a driver leak (llvmpipe leaked a few hundred KB on every draw of a
shader with an unrollable loop, see glsl/include/frame.glsl) shows only there."""

from __future__ import annotations

import gc
from dataclasses import replace

import numpy as np
import pytest
from support.memory import rss_mb

from vkclouds.config import Layer


def small_cfg(**render):
    from vkclouds.presets import load_preset

    cfg = load_preset("default")
    # a fine edge target, so that this small frame still has tessellated patches near the camera
    return replace(cfg, clouds=replace(cfg.clouds, edge_px=3.0), render=replace(cfg.render, width=96, height=54, msaa=1, **render)).validate()


@pytest.mark.parametrize("shading", ["forward", "deferred"])
def test_soak_2000_frames_rss_flat(ctx, shading):
    """2,000 animated frames through the capture path (draws of every pipeline: tessellated, far,
    rings, objects, sky, background; on the deferred path the geometry pass, the surface buffer
    and the light pass too), after a warm-up of 1,000: RSS grows by less than 1 MB (0.5 KB a
    frame). The leaks this guards against were 250 to 370 KB a frame. (The allocator and
    llvmpipe's bins reach a high-water mark of about 1.5 MB at this size within the first 2,000
    frames or so and stay there: measured flat from 2,000 to 6,000 frames, validation on; both
    paths +0.00 MB over these 2,000.)"""
    from vkclouds.renderer.scene import Scene

    cfg = small_cfg(shading=shading)
    scene = Scene.open(ctx, cfg)
    try:
        frame_cfg = [replace(cfg, render=replace(cfg.render, time=i / 30)) for i in range(60)]
        for i in range(1000):
            scene.render(frame_cfg[i % 60])
        assert scene.last_frame.near and scene.last_frame.far and scene.last_frame.rings  # every displaced path
        if shading == "deferred":
            assert scene.renderer.surface is not None  # (the frames did take the deferred path)
        gc.collect()
        before = rss_mb()
        samples = []
        for i in range(2000):
            scene.render(frame_cfg[i % 60])
            if i % 250 == 249:
                samples.append(rss_mb() - before)
        gc.collect()
        growth = rss_mb() - before
    finally:
        scene.close()
    assert growth < 1.0, f"RSS grew {growth:.2f} MB over 2000 frames (samples {np.round(samples, 2).tolist()})"


def test_layer_switches_do_not_leak(ctx):
    """The layer count is a specialisation constant: switching it swaps pipeline sets (kept per
    count), renders with each, and neither the object counts nor RSS grow over many switches."""
    from vkclouds.gpu import live_objects
    from vkclouds.renderer.scene import Scene

    cfg = small_cfg()
    per_count = [replace(cfg, clouds=replace(cfg.clouds, layers=tuple(Layer(1.0 + i, 0.5) for i in range(n)))) for n in (1, 2, 3, 4)]
    scene = Scene.open(ctx, cfg)
    try:
        images = [scene.render(c) for c in per_count]  # builds each count's pipelines once
        assert all(np.abs(images[0].astype(int) - im.astype(int)).max() > 20 for im in images[1:])  # each count draws differently
        assert np.array_equal(scene.render(per_count[2]), images[2])
        for i in range(200):  # warm-up: the driver allocates per pipeline on its first draws
            scene.render(per_count[i % 4])
        baseline = live_objects()
        gc.collect()
        before = rss_mb()
        for i in range(400):
            scene.render(per_count[i % 4])
            assert scene.renderer.layer_count == i % 4 + 1
        gc.collect()
        assert live_objects() == baseline
        assert rss_mb() - before < 1.0
    finally:
        scene.close()
