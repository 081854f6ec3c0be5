"""Offscreen capture: stills of the cloud scene to PNG (atomically, via vkclouds.writers)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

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
    timings: dict = field(default_factory=dict)

    @classmethod
    def open(cls, ctx, cfg, *, use_cache: bool = True, wireframe: bool = False) -> Scene:
        cfg = cfg.validate(ctx.limits.maxImageDimension2D)
        s = cls(ctx, cfg)
        try:
            t0 = time.perf_counter()
            s.volume = generate(ctx, cfg.noise, use_cache=use_cache)
            s.timings["noise_s"] = time.perf_counter() - t0
            r = cfg.render
            s.target = OffscreenTarget(ctx, r.width, r.height, samples=r.msaa)
            t0 = time.perf_counter()
            s.renderer = CloudRenderer(ctx, s.volume, s.target.render_pass, r.msaa, radius=cfg.clouds.radius,
                                       chunk=cfg.clouds.chunk, wireframe=wireframe, objects=cfg.objects,
                                       layers=len(cfg.clouds.layers))
            s.timings["pipelines_s"] = time.perf_counter() - t0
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
