"""The offscreen scene: a noise volume, an offscreen target and the cloud renderer, rendering
frames (and their AOVs) to numpy. The Python API (vkclouds/api.py) renders through it; the
jobs (vkclouds/jobs.py) through the API."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from vkclouds.gpu import CommandBuffer
from vkclouds.gpu.frames import FrameRing
from vkclouds.gpu.targets import COLOR_FORMAT, HDR_FORMAT, OffscreenTarget
from vkclouds.renderer.clouds import CloudRenderer, record_frame
from vkclouds.renderer.display import DisplayPass
from vkclouds.scene.camera import Camera
from vkclouds.scene.contracts import AOVS
from vkclouds.worley.volume import generate

log = logging.getLogger("vkclouds.renderer")


@dataclass
class Scene:
    """A renderer bound to a target size and sample count; reusable for many frames."""

    ctx: object
    cfg: object
    volume: object = None
    target: object = None
    renderer: object = None
    cmd: object = None  # for one-off work (benchmarks' empty pass)
    frames: object = None  # the FrameRing of the frames (one slot, each waited for, unless opened with more)
    last_frame: object = None
    aov_target: object = None  # the AOV passes' float target and renderers, made on first use
    aov_renderers: dict | None = None
    aov_frames: object = None
    hdr: bool = False  # a float target: frames are linear light, unclipped
    display: object = None  # the display pass (an OpenColorIO view's LUT), or None: sRGB

    @classmethod
    def open(
        cls,
        ctx,
        cfg,
        *,
        use_cache: bool = True,
        wireframe: bool = False,
        draw_path: str | None = None,
        hdr: bool = False,
        lut=None,
        slots: int = 1,
        deferred: bool = True,
    ) -> Scene:
        """``hdr``: frames as float16 linear light; ``lut``: a display/view transform's 3D LUT
        (vkclouds/display.py): frames rendered linear, then through it into 8 bits; ``slots``:
        frames that may be in flight at once (``submit(wait=False)``: the benchmark's);
        ``deferred``: the sea lit once a pixel (renderer/clouds.py: DEFERRED_STEPS), else each
        fragment lit (the forward path: tests compare the two)."""
        cfg = cfg.validate(ctx.limits.maxImageDimension2D)
        s = cls(ctx, cfg, hdr=hdr)
        try:
            s.volume = generate(ctx, cfg.noise, use_cache=use_cache)
            r = cfg.render
            linear = hdr or lut is not None
            fmt = HDR_FORMAT if linear else COLOR_FORMAT
            s.target = OffscreenTarget(ctx, r.width, r.height, samples=r.msaa, color_format=fmt, sampled=lut is not None)
            if lut is not None:
                s.display = DisplayPass(ctx, s.target, lut)
            s.renderer = CloudRenderer(
                ctx,
                s.volume,
                s.target.render_pass,
                r.msaa,
                radius=cfg.clouds.radius,
                ring_cell=cfg.clouds.ring_cell,
                wireframe=wireframe,
                objects=cfg.objects,
                layers=len(cfg.clouds.layers),
                draw_path=draw_path,
                slots=slots,
                color_format=fmt if deferred else None,
            )
            s.cmd = CommandBuffer(ctx)
            s.frames = FrameRing(ctx, slots, "the scene's frame commands")
        except BaseException:
            s.close()
            raise
        return s

    def render(self, cfg=None, *, stats=None, flat: bool = False, queries=None, origin=None, keep_all: bool = False) -> np.ndarray:
        """Render one frame with ``cfg`` (same size, sample count, plane radius and ring cell) -> uint8 [H, W, 4]
        sRGB (float16 linear for an HDR scene);
        ``keep_all``: without culling (every patch and ring block drawn)."""
        cfg = (cfg or self.cfg).validate(self.ctx.limits.maxImageDimension2D)
        frame = self.prepare(cfg, flat=flat, origin=origin, keep_all=keep_all)
        self.submit(frame, stats=stats, queries=queries)
        self.last_frame = frame
        return self.readback()

    def readback(self) -> np.ndarray:
        """The last frame: through the display pass where there is one."""
        return self.display.readback() if self.display is not None else self.target.readback()

    def render_view(self, cfg, camera) -> np.ndarray:
        """One frame of ``cfg`` seen by ``camera`` (a scene.camera.Camera: a skybox's face, say)
        instead of the config's own -> uint8 [H, W, 4], the target's memory (copy it to keep it)."""
        self.submit(self.renderer.prepare(cfg, camera, self.target.width, self.target.height))
        return self.readback()

    def prepare(self, cfg, flat: bool = False, origin=None, keep_all: bool = False, slot: int = 0, path: str | None = None):
        """The frame of ``cfg`` into ``slot`` (whose last frame the GPU must be done with:
        ``frames.next_slot()`` says which and waits for it); ``path``: how the sea is lit
        (renderer/pipelines.py: PATHS; the renderer's default unless given)."""
        return self.renderer.prepare(
            cfg,
            Camera.from_config(cfg.camera),
            self.target.width,
            self.target.height,
            slot=slot,
            flat=flat,
            origin=origin,
            keep_all=keep_all,
            path=path,
        )

    def submit(self, frame, *, stats=None, queries=None, wait: bool = True, stamps=None) -> None:
        """Submit ``frame`` (recording it only when its commands differ from the last ones: see
        Frame.record_key), then wait for it unless ``wait`` is false (frames in flight: the
        scene's FrameRing waits for a slot before it is reused); ``last_cpu_s`` is the CPU's part
        (any recording and the submission, not the wait). ``stamps``: a TimestampQueries of
        len(frame.steps) + 1 that record_frame stamps after each step (the benchmark's light pass)."""
        t0 = time.perf_counter()
        frame = frame.with_tails(self.display)  # an OpenColorIO view: the display's LUT last

        def record(cmd):
            if queries is not None:
                queries.reset(cmd)
                queries.write(cmd, 0, stage="top")
            record_frame(cmd, self.target, frame, stats=stats, timestamps=stamps)
            if queries is not None:
                queries.write(cmd, 1)

        # one buffer for the sea, one for the flat baseline and one for each level count, so a
        # benchmark that interleaves them (vkclouds/bench.py) records each once
        place = (frame.slot, frame.flat, frame.path, frame.level_count, stats is not None, queries is not None, stamps is not None)
        cmd = self.frames.record(place, (frame.record_key(), id(stats), id(queries), id(stamps)), record)
        self.frames.submit(frame.slot, cmd, "a cloud frame")
        self.last_cpu_s = time.perf_counter() - t0
        if wait:
            cmd.wait_done("a cloud frame")

    def render_aovs(self, cfg, names) -> dict[str, np.ndarray]:
        """The AOVs ``names`` (of AOVS) of the frame ``cfg``, each from a pass of its own into a
        float target (one sample: data, not pictures, are not antialiased): ``depth`` [H, W]
        linear metres along the camera's axis (+inf: sky), ``normal`` [H, W, 3] the geometric
        world normal (0 where nothing is), ``mask`` [H, W, 4] the coverage of the sea, the
        background clouds, the objects and the sky (summing to 1)."""
        cfg = (cfg or self.cfg).validate(self.ctx.limits.maxImageDimension2D)
        if self.aov_target is None:
            r = self.cfg.render
            self.aov_renderers = {}
            self.aov_target = OffscreenTarget(self.ctx, r.width, r.height, samples=1, color_format="VK_FORMAT_R32G32B32A32_SFLOAT")
            self.aov_frames = FrameRing(self.ctx, 1, "the scene's AOV commands")
        out = {}
        for name in names:
            mode = AOVS[name]
            if mode not in self.aov_renderers:
                self.aov_renderers[mode] = CloudRenderer(
                    self.ctx,
                    self.volume,
                    self.aov_target.render_pass,
                    1,
                    radius=self.cfg.clouds.radius,
                    ring_cell=self.cfg.clouds.ring_cell,
                    objects=self.cfg.objects,
                    layers=len(self.cfg.clouds.layers),
                    aov=mode,
                )
            renderer = self.aov_renderers[mode]
            frame = renderer.prepare(cfg, Camera.from_config(cfg.camera), self.aov_target.width, self.aov_target.height)
            cmd = self.aov_frames.record(mode, frame.record_key(), lambda c, f=frame: record_frame(c, self.aov_target, f))
            self.aov_frames.submit(0, cmd, "an AOV pass")
            cmd.wait_done("an AOV pass")
            px = self.aov_target.color.readback()
            if name == "depth":
                out[name] = np.ascontiguousarray(px[..., 0])
            elif name == "normal":
                out[name] = np.ascontiguousarray(px[..., :3])
            else:
                rgb = np.clip(px[..., :3], 0.0, 1.0)
                out[name] = np.concatenate([rgb, np.clip(1.0 - rgb.sum(axis=2, keepdims=True), 0.0, 1.0)], axis=2)
        return out

    def close(self) -> None:
        if self.aov_frames is not None:
            self.aov_frames.close()
            self.aov_frames = None
        for r in (self.aov_renderers or {}).values():
            r.close()
        self.aov_renderers = None
        if self.aov_target is not None:
            self.aov_target.close()
            self.aov_target = None
        for name in ("frames", "cmd", "display", "renderer", "target", "volume"):
            obj = getattr(self, name)
            if obj is not None:
                obj.close()
                setattr(self, name, None)
