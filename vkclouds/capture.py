"""Offscreen capture: a Scene (noise volume, offscreen target, renderer) rendering frames to
numpy, and the still and animation jobs of `vkclouds capture` (files written through
vkclouds.writers, atomically)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from vkclouds.gpu import CommandBuffer
from vkclouds.gpu.targets import OffscreenTarget
from vkclouds.noise.volume import generate
from vkclouds.render.clouds import CloudRenderer, record_frame
from vkclouds.scene.camera import Camera

log = logging.getLogger("vkclouds.capture")


@dataclass
class Scene:
    """A renderer bound to a target size and sample count; reusable for many frames."""

    ctx: object
    cfg: object
    volume: object = None
    target: object = None
    renderer: object = None
    cmd: object = None
    last_frame: object = None

    @classmethod
    def open(cls, ctx, cfg, *, use_cache: bool = True, wireframe: bool = False) -> Scene:
        cfg = cfg.validate(ctx.limits.maxImageDimension2D)
        s = cls(ctx, cfg)
        try:
            s.volume = generate(ctx, cfg.noise, use_cache=use_cache)
            r = cfg.render
            s.target = OffscreenTarget(ctx, r.width, r.height, samples=r.msaa)
            s.renderer = CloudRenderer(ctx, s.volume, s.target.render_pass, r.msaa, radius=cfg.clouds.radius,
                                       chunk=cfg.clouds.chunk, wireframe=wireframe, objects=cfg.objects,
                                       layers=len(cfg.clouds.layers))
            s.cmd = CommandBuffer(ctx)
        except BaseException:
            s.close()
            raise
        return s

    def render(self, cfg=None, *, stats=None, flat: bool = False, queries=None, origin=None) -> np.ndarray:
        """Render one frame with ``cfg`` (same size, sample count and plane radius) -> uint8 [H, W, 4]."""
        cfg = (cfg or self.cfg).validate(self.ctx.limits.maxImageDimension2D)
        frame = self.prepare(cfg, flat=flat, origin=origin)
        self.submit(frame, stats=stats, queries=queries)
        self.last_frame = frame
        return self.target.readback()

    def prepare(self, cfg, flat: bool = False, origin=None):
        return self.renderer.prepare(cfg, Camera.from_config(cfg.camera), self.target.width, self.target.height, flat=flat, origin=origin)

    def submit(self, frame, *, stats=None, queries=None) -> None:
        cmd = self.cmd
        cmd.begin()
        if queries is not None:
            queries.reset(cmd)
            queries.write(cmd, 0, stage="top")
        record_frame(cmd, self.target, self.renderer, frame, stats=stats)
        if queries is not None:
            queries.write(cmd, 1)
        cmd.end()
        cmd.submit_and_wait("a cloud frame")

    def close(self) -> None:
        for name in ("cmd", "renderer", "target", "volume"):
            obj = getattr(self, name)
            if obj is not None:
                obj.close()
                setattr(self, name, None)


MAX_FRAMES = 100000  # frames in one animation


def check_still_target(path: str) -> None:
    """OutputError before any GPU work unless ``path`` can take a still (an animation target gets
    a pointer to --frames/--duration)."""
    from pathlib import Path

    from vkclouds.errors import ConfigError
    from vkclouds.writers import ANIMATION_EXTENSIONS, check_writable, is_sequence_pattern

    if is_sequence_pattern(path) or Path(path).suffix.lower() in ANIMATION_EXTENSIONS:
        raise ConfigError(f"{path} is an animation target: give --frames N or --duration SECONDS (a still is .png, .jpg, .webp or .tif)")
    check_writable(path, "still")


def still(ctx, cfg, path: str, *, use_cache: bool = True) -> None:
    """Render ``cfg`` once and write it to ``path`` (format from the extension)."""
    from vkclouds.writers import write_image

    cfg = cfg.validate(ctx.limits.maxImageDimension2D)
    scene = Scene.open(ctx, cfg, use_cache=use_cache)
    try:
        image = scene.render()
    finally:
        scene.close()
    write_image(path, image[..., :3])


def animation_writer(cfg, path: str, frames: int, fps: float):
    """The writer for ``frames`` frames at ``fps`` into ``path``, every check done up front."""
    from vkclouds.errors import ConfigError
    from vkclouds.writers import AnimationWriter

    if not 1 <= frames <= MAX_FRAMES:
        raise ConfigError(f"an animation needs 1 to {MAX_FRAMES} frames (--duration x --fps, or --frames), got {frames}")
    last = cfg.render.time + (frames - 1) / fps
    if not -1e6 <= last <= 1e6:
        raise ConfigError(f"the last frame's time {last:g} s is beyond render.time's range (-1e6 to 1e6)")
    return AnimationWriter(path, fps, frames, (cfg.render.width, cfg.render.height))


def animation(ctx, cfg, writer, frames: int, fps: float, *, use_cache: bool = True) -> None:
    """Frames at t = render.time + i / fps into ``writer`` (GIF, video or image sequence)."""
    cfg = cfg.validate(ctx.limits.maxImageDimension2D)
    scene = Scene.open(ctx, cfg, use_cache=use_cache)
    try:
        with writer:
            for i in range(frames):
                frame_cfg = replace(cfg, render=replace(cfg.render, time=cfg.render.time + i / fps))
                writer.add(scene.render(frame_cfg)[..., :3])
    finally:
        scene.close()
