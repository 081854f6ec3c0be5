"""`vkclouds view`: a GLFW window presenting through a Vulkan swapchain, drawn with the same
``record_frame`` as `vkclouds capture`; fly camera, live tuning keys, screenshots, shader reload.

Two frames in flight (per-slot command buffer, semaphores, uniforms and index lists), a
frame-rate cap (FIFO is not paced under Xvfb), rebuilds on resize / out-of-date / suboptimal,
and rendering pauses while the window is minimised.
"""

from __future__ import annotations

import logging
import os
import statistics
import sys
import time
from collections import deque
from dataclasses import replace

import numpy as np

from vkclouds.config import Bookmark, Config, Layer, schema, tuning_limits, tuning_limits_of
from vkclouds.display import resolve_view
from vkclouds.errors import ConfigError, DeviceUnsuitable, ExtraMissing, VkcloudsError
from vkclouds.extras import need
from vkclouds.gpu import CommandBuffer, Context
from vkclouds.gpu.commands import PipelineStatistics, TimestampQueries
from vkclouds.gpu.frames import FrameRing
from vkclouds.gpu.selection import RENDER
from vkclouds.gpu.swapchain import PRESENT_SRC, Swapchain, create_surface
from vkclouds.gpu.targets import HDR_FORMAT, OffscreenTarget, vk_layout
from vkclouds.inspector import Inspector
from vkclouds.presets import load_preset, preset_text
from vkclouds.renderer.aov_view import AovView
from vkclouds.renderer.clouds import IN_RENDER_PASS, PASS_NAMES, RENDER_PASS, CloudRenderer, pass_figures, record_frame
from vkclouds.renderer.display import DISPLAY_FORMAT, DisplayLut, DisplayPass
from vkclouds.renderer.ui import UiPass
from vkclouds.scene.camera import Camera
from vkclouds.scene.layouts import MAX_LAYERS
from vkclouds.worley.volume import generate
from vkclouds.writers import write_bytes, write_image

log = logging.getLogger("vkclouds.viewer")

HELP = """vkclouds viewer keys
  W/A/S/D     fly forward / left / back / right     Q/E  down / up     Shift  4x faster
  right drag  look around
  1 / 2       displacement - / +                    3 / 4  scroll speed - / +
  5 / 6       fewer / more layers                   7 / 8  coarser / finer tessellation
  F           wireframe                             Space  pause time
  P           save a screenshot PNG                 R      reload shaders from spirv/
  Tab         show / hide the inspector panel       H      this help
  Esc         quit"""

MOVE_SPEED = 8.0  # metres per second
LOOK_SPEED = 0.15  # degrees per pixel of mouse drag


class NoDisplay(VkcloudsError):
    pass


def _clamp(key: str, v: float) -> float:
    """A tuning key's new value, kept inside the parameter's range from the schema."""
    lo, hi = tuning_limits(key)
    return min(hi, max(lo, v))


STATS_FRAMES = 4096  # --stats: medians over the last this many frames


class InputState:
    """What the user drives: the flown camera (its position and heading), the time and whether it
    runs, a right-button drag, the pointer, a resize, and what keys ask for between frames (a
    screenshot, a shader reload, the fill mode), which the loop carries out."""

    def __init__(self, cfg, paused: bool = False):
        cam = Camera.from_config(cfg.camera)
        self.pos = np.array(cam.position, np.float64)
        self.yaw, self.pitch = cam.yaw, cam.pitch
        self.time = cfg.render.time
        self.paused = paused
        self.drag = None  # where a right-button drag was last (window coordinates)
        self.cursor = None  # the pointer at the last motion event (window coordinates)
        self.resized = False
        self.want_screenshot = False
        self.want_reload = False
        self.want_wire = None  # the fill mode asked for (None: no change)


class FrameStats:
    """What the viewer measures of its frames, for --stats, the panel and the title (the last
    STATS_FRAMES frames only: a viewer left running for hours must not grow): the frames' times,
    the CPU's parts of each, the GPU's milliseconds per step of the frame (its timestamps, named
    as the frame's steps were: vkclouds/renderer/clouds.py, Frame.steps; "ui" the panel's), and
    per panel state (open, closed) the CPU's and the GPU's whole frame and the panel's own pass."""

    def __init__(self):
        self.frame_times: deque[float] = deque(maxlen=STATS_FRAMES)
        # seconds per frame. cpu: everything the CPU does for a frame but wait (input and fly,
        # uniforms, any recording, the submission); acquire and present are the driver's and may wait too
        self.spent = {k: deque(maxlen=STATS_FRAMES) for k in ("wait", "acquire", "record", "present", "cpu", "ui")}
        self.gpu_ms: dict[str, deque] = {k: deque(maxlen=STATS_FRAMES) for k in PASS_NAMES}
        self.stamped: list[tuple[str, ...]] = [(), ()]  # the names of the steps a slot's last frame stamped, in order
        self.last_names: tuple[str, ...] = ()  # the last frame's steps, as the figures name them
        self.raw_names: tuple[str, ...] = ()  # ... as the frame named them
        self.by_panel = {state: {k: deque(maxlen=STATS_FRAMES) for k in ("cpu", "gpu", "pass")} for state in ("open", "closed")}
        self.panel_state = ["closed", "closed"]  # a slot's last frame's
        self.primitives = 0  # the triangles of the last frame read back (pipeline statistics)
        # a device that rasterises a render pass's draws at its end (a CPU one: llvmpipe): its
        # draw steps are one figure, the render pass's, and say why (``binned``, the device's name)
        self.binned: str | None = None

    def unattributed(self) -> str | None:
        """What --stats and the panel say in place of the draw steps' own times, where a device
        cannot give them."""
        if not self.binned:
            return None
        shown = pass_figures(self.raw_names or PASS_NAMES)
        bins = {}
        for name, figure in shown.items():
            if name in IN_RENDER_PASS and figure != name:
                bins.setdefault(figure, []).append(name)
        if not bins:
            bins = {RENDER_PASS: list(IN_RENDER_PASS)}
        parts = "; ".join(f"the sum of {', '.join(names)} is '{figure}'" for figure, names in bins.items())
        return f"not timed one by one on {self.binned}, which rasterises a render pass's draws at its end; {parts}"

    def _shown(self, names: tuple[str, ...]) -> tuple[str, ...]:
        """The steps as the figures name them: on a binning device the render pass's steps as one."""
        if not self.binned:
            return names
        figures = pass_figures(names)
        return tuple(dict.fromkeys(figures.get(n, n) for n in names))

    def stamped_frame(self, slot: int, names: tuple[str, ...], timed: bool) -> None:
        """The frame just recorded into ``slot``: its steps, as its timestamps will name them."""
        self.stamped[slot] = names if timed else ()
        self.last_names = self._shown(names)
        self.raw_names = names

    def read_timestamps(self, slot: int, ts, with_panel: bool) -> None:
        """The GPU milliseconds of each step of the slot's last frame (its timestamps, named as
        its steps were), and with a panel, per its state the whole frame's and its own pass."""
        names = self.stamped[slot]
        if not names:
            return
        intervals = ts.intervals_ms(len(names) + 1)
        merged: dict[str, float] = {}
        figures = pass_figures(names) if self.binned else {}
        for name, ms in zip(names, intervals, strict=True):
            key = figures.get(name, name)
            merged[key] = merged.get(key, 0.0) + ms
        for name, ms in merged.items():
            self.gpu_ms.setdefault(name, deque(maxlen=STATS_FRAMES)).append(ms)
        if with_panel:
            self.by_panel[self.panel_state[slot]]["gpu"].append(sum(intervals))
            if names[-1] == "ui":  # the panel's own pass, the last stamp's interval
                self.by_panel["open"]["pass"].append(intervals[-1])

    def account(self, slot: int, spent: dict, now: float, period: float, inspector) -> None:
        """A frame's CPU times (``spent``, s), then the frame cap's sleep, and the frame's time
        (the panel's graph takes them too)."""
        if inspector is not None:
            self.by_panel[self.panel_state[slot]]["cpu"].append(1e3 * spent["cpu"])
        for key, dt_ in spent.items():
            self.spent[key].append(dt_)
        left = period - (time.perf_counter() - now)
        if left > 0:
            time.sleep(left)
        self.frame_times.append(time.perf_counter() - now)
        if inspector is not None:
            inspector.frame_ms.append(1e3 * self.frame_times[-1])
            inspector.cpu_ms.append(1e3 * self.spent["cpu"][-1])

    def recent_frame_s(self) -> float:
        """The median of the last 30 frames' times (the title's)."""
        return statistics.median(list(self.frame_times)[-30:])

    def summary(self) -> dict:
        """--stats: medians (the first two frames left out), per CPU part and per GPU step, and the
        panel's cost open against closed once it has been open."""
        times = list(self.frame_times)[2:] or list(self.frame_times)
        med = statistics.median(times) if times else float("nan")
        return {
            "stats_frames": len(times),
            "median_frame_s": med,
            "fps": 1 / med if times else 0.0,
            "spent_ms": {k: 1e3 * statistics.median(list(v)[2:] or v) for k, v in self.spent.items() if v},
            "gpu_ms": {k: statistics.median(list(v)[2:] or v) for k, v in self.gpu_ms.items() if v},
            "gpu_ms_note": self.unattributed(),
            # open against closed, once the panel has been open (not for a run it never showed in)
            "by_panel": {state: {k: (statistics.median(v), len(v)) for k, v in d.items() if v} for state, d in self.by_panel.items() if d["cpu"]}
            if self.by_panel["open"]["cpu"]
            else {},
        }


class Viewer:
    def __init__(
        self,
        cfg,
        *,
        vsync: bool = True,
        msaa: int | None = None,
        fps_cap: float = 60.0,
        frames: int = 0,
        screenshot: str | None = None,
        paused: bool = False,
        validation: bool | None = None,
        gpu: str | None = None,
        title: str = "vkclouds",
        ui: bool = True,
        screenshot_ui: bool = False,
    ):
        self.cfg = cfg
        self.vsync, self.msaa_arg, self.fps_cap, self.max_frames = vsync, msaa, fps_cap, frames
        self.screenshot_path = screenshot
        self.validation, self.gpu, self.title = validation, gpu, title
        self.input = InputState(cfg, paused)
        self.stats = FrameStats()
        self.ui_wanted = ui
        self.screenshot_ui = screenshot_ui  # screenshots with the panel over them (as the window shows it)
        self.last_draw = None  # the panel's last draw data
        self.inspector = None  # the panel (vkclouds/inspector.py), once the window is open
        self.no_panel = ""  # why there is none (its extra is missing): printed when Tab asks for it
        self.ui_pass, self.ui_build, self.atlas = None, None, None
        self.renderer = self.volume = None
        self.built_for = None
        self.aov_view, self.aov_key = None, None  # the window's AOV view (the panel's "view" combo)
        self.timestamps: list = []  # per slot, the frame's timestamp queries (None: the device has none)

    # ------------------------------------------------------------------ config edits from keys
    def camera(self) -> Camera:
        c = self.cfg.camera
        return Camera(tuple(float(x) for x in self.input.pos), self.input.yaw, self.input.pitch, c.fov, c.near, c.far)

    def frame_cfg(self, width: int, height: int):
        cam = replace(self.cfg.camera, position=tuple(float(x) for x in self.input.pos), look_at=None, yaw=self.input.yaw, pitch=self.input.pitch)
        return replace(self.cfg, camera=cam, render=replace(self.cfg.render, width=width, height=height, time=self.input.time))

    def state(self, width: int, height: int):
        """The viewer's current state as a whole config: what it shows at ``width`` x ``height``
        (camera, time, tuned parameters, the sample count it draws with): `view --save-preset`."""
        cfg = self.frame_cfg(width, height)
        return replace(cfg, render=replace(cfg.render, msaa=self.msaa or cfg.render.msaa))

    def _clouds(self, **kw) -> None:
        self.cfg = replace(self.cfg, clouds=replace(self.cfg.clouds, **kw))

    # the keys ImGui's fields take (Tab is the viewer's: it shows and hides the panel)
    UI_KEYS = {
        "KEY_LEFT": "left_arrow", "KEY_RIGHT": "right_arrow", "KEY_UP": "up_arrow", "KEY_DOWN": "down_arrow",
        "KEY_ENTER": "enter", "KEY_KP_ENTER": "keypad_enter", "KEY_BACKSPACE": "backspace", "KEY_DELETE": "delete",
        "KEY_HOME": "home", "KEY_END": "end", "KEY_ESCAPE": "escape", "KEY_LEFT_CONTROL": "left_ctrl", "KEY_RIGHT_CONTROL": "right_ctrl",
        "KEY_LEFT_SHIFT": "left_shift", "KEY_RIGHT_SHIFT": "right_shift", "KEY_A": "a", "KEY_C": "c", "KEY_V": "v", "KEY_X": "x", "KEY_Z": "z",
    }  # fmt: skip

    def on_char(self, window, codepoint) -> None:
        if self.inspector is not None:
            self.inspector.char(codepoint)

    def on_scroll(self, window, dx, dy) -> None:
        if self.inspector is not None:
            self.inspector.scroll(dx, dy)

    def on_key(self, window, key, scancode, action, mods) -> None:
        glfw = need("glfw", "the viewer")
        ins = self.inspector
        if ins is not None and self._panel_takes_key(glfw, ins, key, action, mods):
            return  # typing into a field: the viewer's keys wait
        if action != glfw.PRESS:
            return
        if key == glfw.KEY_TAB:
            if ins is not None:
                ins.show(not ins.visible)
                ins.dump_rects(force=True)
            elif self.no_panel:
                self._say_no_panel()  # what Tab would show, and how to install it
            return
        if key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(window, True)
        act = self._key_actions(glfw).get(key)
        if act is not None:
            act()
        if key in self._tuning_keys(glfw):
            c = self.cfg.clouds
            print(
                f"displacement {c.displacement:g} m, scroll x{c.scroll[1] / 0.010:.2f}, {len(c.layers)} layer(s), edge target {c.edge_px:.1f} px",
                flush=True,
            )

    def _panel_takes_key(self, glfw, ins, key, action, mods) -> bool:
        """The key event for the panel: the modifiers first, as ImGui wants them (ctrl+a selects
        a field's text, ctrl+click types into a slider; a modifier's own event carries the state
        before it), then its keys; whether it takes the keyboard (typing into a field)."""
        if action not in (glfw.PRESS, glfw.RELEASE, glfw.REPEAT):
            return False
        held = action != glfw.RELEASE
        ctrl = held if key in (glfw.KEY_LEFT_CONTROL, glfw.KEY_RIGHT_CONTROL) else bool(mods & glfw.MOD_CONTROL)
        shift = held if key in (glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT) else bool(mods & glfw.MOD_SHIFT)
        ins.key("mod_ctrl", ctrl)
        ins.key("mod_shift", shift)
        for name, im_name in self.UI_KEYS.items():
            if key == getattr(glfw, name):
                ins.key(im_name, held)
        return bool(ins.wants_keyboard)

    @staticmethod
    def _tuning_keys(glfw) -> tuple:
        return (glfw.KEY_1, glfw.KEY_2, glfw.KEY_3, glfw.KEY_4, glfw.KEY_5, glfw.KEY_6, glfw.KEY_7, glfw.KEY_8)

    def _key_actions(self, glfw) -> dict:
        """What each of the viewer's keys does (HELP lists them)."""
        c = self.cfg.clouds

        def set_flag(name):
            return lambda: setattr(self.input, name, True)

        def fewer_layers():
            if len(c.layers) > 1:
                self._clouds(layers=c.layers[:-1])

        def more_layers():
            if len(c.layers) < MAX_LAYERS:
                last = c.layers[-1]
                lo, hi = tuning_limits_of(Layer, "tiling")
                self._clouds(layers=(*c.layers, Layer(min(hi, last.tiling * 2.7), last.weight * 0.55)))

        return {
            glfw.KEY_SPACE: lambda: setattr(self.input, "paused", not self.input.paused),
            glfw.KEY_1: lambda: self._clouds(displacement=_clamp("clouds.displacement", c.displacement - 1.0)),
            glfw.KEY_2: lambda: self._clouds(displacement=_clamp("clouds.displacement", c.displacement + 1.0)),
            glfw.KEY_3: lambda: self._clouds(scroll=tuple(_clamp("clouds.scroll", x * 0.8) for x in c.scroll)),
            glfw.KEY_4: lambda: self._clouds(scroll=tuple(_clamp("clouds.scroll", x * 1.25) for x in c.scroll)),
            glfw.KEY_5: fewer_layers,
            glfw.KEY_6: more_layers,
            glfw.KEY_7: lambda: self._clouds(edge_px=_clamp("clouds.edge_px", c.edge_px * 1.25)),
            glfw.KEY_8: lambda: self._clouds(edge_px=_clamp("clouds.edge_px", c.edge_px * 0.8)),
            glfw.KEY_F: set_flag("want_wire"),
            glfw.KEY_P: set_flag("want_screenshot"),
            glfw.KEY_R: set_flag("want_reload"),
            glfw.KEY_H: lambda: print(HELP, flush=True),
        }

    def on_mouse_button(self, window, button, action, mods) -> None:
        glfw = need("glfw", "the viewer")
        if self.inspector is not None:
            self.inspector.mouse_button(button, action == glfw.PRESS)
            if self.inspector.wants_mouse and action == glfw.PRESS:
                return  # a click on the panel is the panel's
        if button == glfw.MOUSE_BUTTON_RIGHT:
            # the press's position is the last motion event's, not the pointer's now: a slow
            # frame hands over the press and the drag's motion in one poll, and the pointer has
            # already moved on by then
            where = self.input.cursor if self.input.cursor is not None else glfw.get_cursor_pos(window)
            self.input.drag = where if action == glfw.PRESS else None

    def on_cursor(self, window, x, y) -> None:
        self.input.cursor = (x, y)
        if self.inspector is not None:
            self.inspector.mouse_pos(x, y)
        if self.input.drag is not None:
            dx, dy = x - self.input.drag[0], y - self.input.drag[1]
            self.input.drag = (x, y)
            self.input.yaw = (self.input.yaw + dx * LOOK_SPEED + 180.0) % 360.0 - 180.0
            self.input.pitch = max(-89.0, min(89.0, self.input.pitch - dy * LOOK_SPEED))

    def fly(self, window, dt: float) -> None:
        glfw = need("glfw", "the viewer")
        if self.inspector is not None and self.inspector.wants_keyboard:
            return  # typing into the panel: W, A, S, D are letters there

        def down(k):
            return glfw.get_key(window, k) == glfw.PRESS

        cam = self.camera()
        right, _, fwd = cam.basis()
        move = np.zeros(3)
        move += fwd * (down(glfw.KEY_W) - down(glfw.KEY_S))
        move += right * (down(glfw.KEY_D) - down(glfw.KEY_A))
        move[1] += down(glfw.KEY_E) - down(glfw.KEY_Q)
        n = np.linalg.norm(move)
        if n > 0:
            fast = 4.0 if down(glfw.KEY_LEFT_SHIFT) or down(glfw.KEY_RIGHT_SHIFT) else 1.0
            self.input.pos += move / n * MOVE_SPEED * fast * dt

    # ------------------------------------------------------------------ main loop
    def _say_no_panel(self) -> None:
        """Why there is no panel, and how to install it: a notice on stderr, not the command's output."""
        print(f"vkclouds: note: {self.no_panel}", file=sys.stderr, flush=True)

    def run(self) -> dict:
        glfw = need("glfw", "the viewer")
        r = self.cfg.render
        self.view = resolve_view(r.view, r.display, r.ocio_config)  # a bad view: said before any window opens
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise NoDisplay("no display: DISPLAY is not set, so no window can open (vkclouds capture renders without one)")
        # GLFW reports a failed connection as a Python warning too: the one line below says it
        reporting, glfw.ERROR_REPORTING = glfw.ERROR_REPORTING, "ignore"
        try:
            ok = glfw.init()
        finally:
            glfw.ERROR_REPORTING = reporting
        if not ok:
            display = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
            raise NoDisplay(f"no display: GLFW could not open {display!r} (vkclouds capture renders without one)")
        try:
            return self._run_window(glfw)
        finally:
            glfw.terminate()

    def _run_window(self, glfw) -> dict:
        r = self.cfg.render
        glfw.window_hint(glfw.CLIENT_API, glfw.NO_API)
        glfw.window_hint(glfw.RESIZABLE, True)
        window = glfw.create_window(r.width, r.height, self.title, None, None)
        if not window:
            raise NoDisplay("no display: GLFW could not create a window (vkclouds capture renders without one)")
        self.window = window
        glfw.set_key_callback(window, self.on_key)
        glfw.set_mouse_button_callback(window, self.on_mouse_button)
        glfw.set_cursor_pos_callback(window, self.on_cursor)
        glfw.set_char_callback(window, self.on_char)
        glfw.set_scroll_callback(window, self.on_scroll)
        glfw.set_framebuffer_size_callback(window, lambda *_: setattr(self.input, "resized", True))
        exts = tuple(glfw.get_required_instance_extensions() or ())
        try:
            with Context(
                validation=self.validation, gpu=self.gpu, instance_extensions=exts, device_extensions=("VK_KHR_swapchain",), requirements=RENDER
            ) as ctx:
                self.msaa = self.msaa_arg or (1 if ctx.is_cpu else 4)
                self.stats.binned = ctx.device_name if ctx.is_cpu else None
                surface = create_surface(ctx, window)
                fbw, fbh = glfw.get_framebuffer_size(window)
                sc = Swapchain(ctx, surface, fbw, fbh, vsync=self.vsync, samples=self.msaa, linear=self.view is not None)
                self.display_lut = DisplayLut(ctx, self.view.bake()) if self.view is not None else None
                self.display, self.display_build = None, None
                renderer = self._build_renderer(ctx, sc)
                # two frames in flight: per slot a command buffer and an acquire semaphore, per
                # swapchain image the render-done semaphore present waits on (gpu/frames.py)
                ring = FrameRing(ctx, 2, "the window's frame commands", present=True)
                stats = [PipelineStatistics(ctx) if "pipelineStatisticsQuery" in ctx.features else None for _ in range(2)]
                try:
                    # the first stamp, one after each of the renderer's steps, a tail's and the panel's
                    self.timestamps = [TimestampQueries(ctx, 1 + len(PASS_NAMES) + 2) for _ in range(2)]
                except DeviceUnsuitable:
                    self.timestamps = [None, None]
                try:  # (--no-ui: made hidden, Tab shows it)
                    self.inspector = Inspector(sc.width, sc.height, visible=self.ui_wanted)
                except ExtraMissing as exc:  # the viewer runs on without its panel
                    self.no_panel = f"no inspector panel: {exc}"
                    if self.ui_wanted:
                        self._say_no_panel()
                log.info("window %dx%d, %s, %dx MSAA, present mode %s", sc.width, sc.height, sc.format_name, self.msaa, sc.present_mode_name)
                result = self._loop(glfw, window, ctx, sc, renderer, ring, stats, record_frame)
                ctx.check_validation()
                if self.screenshot_path:
                    self.save_screenshot(ctx, sc, self.renderer, self.screenshot_path)
                ctx.wait_idle()
                for obj in (self.display, self.display_lut, self.ui_pass, self.aov_view, *self.timestamps, self.renderer, self.volume):
                    if obj is not None:
                        obj.close()
                if self.inspector is not None:
                    self.inspector.close()
                return result
        finally:
            glfw.destroy_window(window)

    def _built(self) -> tuple:
        """What the renderer was made for: the noise, the sea's mesh (radius, ring cell), the world objects."""
        return (self.cfg.noise, (self.cfg.clouds.radius, self.cfg.clouds.ring_cell), self.cfg.objects)

    def _build_renderer(self, ctx, sc):
        self.volume = generate(ctx, self.cfg.noise)
        self.renderer = CloudRenderer(
            ctx,
            self.volume,
            sc.render_pass,
            self.msaa,
            radius=self.cfg.clouds.radius,
            ring_cell=self.cfg.clouds.ring_cell,
            slots=2,
            color_format=sc.color_format,
            objects=self.cfg.objects,
            layers=len(self.cfg.clouds.layers),
        )
        self.built_for = self._built()
        return self.renderer

    def _rebuild_if_needed(self, ctx, sc, ring, renderer):
        """A new noise volume and renderer once the panel changed what they were made from
        (the frame in between waits for the rebuild, no longer)."""
        if self._built() == self.built_for:
            return renderer
        t0 = time.perf_counter()
        ring.wait_all()
        ctx.wait_idle()
        wire = renderer.wireframe
        old_noise, (old_radius, old_ring_cell), old_objects = self.built_for
        if self.aov_view is not None:  # it draws with the old volume
            self.aov_view.close()
            self.aov_view = None
        renderer.close()
        self.volume.close()
        try:
            renderer = self._build_renderer(ctx, sc)
        except VkcloudsError as exc:  # a volume the device cannot hold, say: the panel says so, the old one comes back
            if self.volume is not None and not self.volume.closed:
                self.volume.close()
            clouds = replace(self.cfg.clouds, radius=old_radius, ring_cell=old_ring_cell)
            self.cfg = replace(self.cfg, noise=old_noise, clouds=clouds, objects=old_objects)
            renderer = self._build_renderer(ctx, sc)
            if self.inspector is not None:
                self.inspector.error = str(exc)
            print(f"kept the old noise volume: {exc}", flush=True)
        if wire:
            renderer.set_wireframe(True)
        print(f"rebuilt the noise volume and the sea in {time.perf_counter() - t0:.2f} s", flush=True)
        return renderer

    def _loop(self, glfw, window, ctx, sc, renderer, ring, stats, record_frame) -> dict:
        n = 0
        last = time.perf_counter()
        title_at = last
        period = 1.0 / self.fps_cap if self.fps_cap > 0 else 0.0
        while not glfw.window_should_close(window):
            glfw.poll_events()
            fbw, fbh = glfw.get_framebuffer_size(window)
            if fbw == 0 or fbh == 0 or glfw.get_window_attrib(window, glfw.ICONIFIED):
                glfw.wait_events_timeout(0.1)  # minimised: render nothing until restored
                last = time.perf_counter()
                continue
            now = time.perf_counter()
            dt, last = now - last, now
            self.fly(window, dt)
            if not self.input.paused:
                self.input.time += dt
            t_wait = time.perf_counter()
            slot, waited = ring.next_slot()
            if waited and stats[slot] is not None:
                self.stats.primitives = stats[slot].results()["clipping_invocations"]
            ts = self.timestamps[slot] if self.timestamps else None
            if waited and ts is not None:
                self.stats.read_timestamps(slot, ts, self.inspector is not None)
            if self.input.want_wire is not None or self.input.want_reload or self.input.want_screenshot:
                self._handle_requests(ctx, sc, renderer)
            if self.input.resized or (fbw, fbh) != (sc.width, sc.height):
                sc.rebuild(fbw, fbh)
                self.input.resized = False
            t_acq = time.perf_counter()
            if not sc.acquire(ring.acquired[slot]):
                sc.rebuild(fbw, fbh)
                continue
            t_rec = time.perf_counter()
            draw = self._panel(ctx, sc, dt)
            self.stats.panel_state[slot] = "open" if draw is not None else "closed"
            renderer = self._rebuild_if_needed(ctx, sc, ring, renderer)
            t_ui = time.perf_counter()
            done = self._record_and_submit(ctx, sc, ring, renderer, slot, draw, stats[slot], ts, record_frame)
            t_pre = time.perf_counter()
            if not sc.present(done):
                sc.rebuild(*glfw.get_framebuffer_size(window))
            t_end = time.perf_counter()
            cpu = (t_wait - now) + (t_pre - t_rec)
            spent = {"wait": t_acq - t_wait, "acquire": t_rec - t_acq, "record": t_pre - t_ui, "present": t_end - t_pre, "cpu": cpu}
            if draw is not None:
                spent["ui"] = t_ui - t_rec  # the panel's CPU time, on the frames that draw it
            self.stats.account(slot, spent, now, period, self.inspector)
            n += 1
            if now - title_at > 0.5 and len(self.stats.frame_times) > 1:
                self._title(glfw, window, sc)
                title_at = now
            if self.max_frames and n >= self.max_frames:
                break
        ring.wait_all()
        return {
            "frames": n,
            "width": sc.width,
            "height": sc.height,
            "msaa": self.msaa,
            "present_mode": sc.present_mode_name,
            "camera": tuple(float(x) for x in self.input.pos),
            "yaw": self.input.yaw,
            "pitch": self.input.pitch,
            "time": self.input.time,
            **self.stats.summary(),
        }

    def _record_and_submit(self, ctx, sc, ring, renderer, slot: int, draw, stats, ts, record_frame):
        """This frame: the scene (or an AOV view of it) with its tails and the panel's draw lists
        ``draw`` (None: no panel), recorded where what it draws changed, and submitted; the
        semaphore present waits on."""
        cfg = self.frame_cfg(sc.width, sc.height)
        mode = self.inspector.view if self.inspector is not None else "beauty"
        ui = self.ui_pass if draw is not None else None  # the panel: the frame's last step, in its own commands
        if mode != "beauty":  # an AOV view: its values into a float target, shown as a picture
            view = self._aov_view(ctx, sc, mode, renderer)
            frame = view.renderer.prepare(cfg, self.camera(), sc.width, sc.height, slot=slot).with_tails(view, ui, image=sc.index)
            target, stats = view.target, None
        else:
            # an OpenColorIO view: the half-float frame through its LUT into the image
            frame = renderer.prepare(cfg, self.camera(), sc.width, sc.height, slot=slot).with_tails(self._display_pass(ctx, sc), ui, image=sc.index)
            target = sc
        # one command buffer per slot and swapchain image, recorded again only when what it
        # draws changes (pipelines, settings, a resize): a frame is the uniforms and a submit
        key = (mode, frame.record_key(), sc.builds, id(stats), id(ts))

        def record(c, f=frame, t=target, s=stats, stamps=ts):
            record_frame(c, t, f, stats=s, timestamps=stamps)

        ui_cmds = [self.ui_pass.record(slot, sc.index, draw, ts, frame.names.index("ui") + 1)] if ui is not None else []
        self.stats.stamped_frame(slot, frame.names, ts is not None)
        cmd = ring.record((slot, sc.index), key, record)
        return ring.submit(slot, cmd, "a window frame", image=sc.index, after=ui_cmds)

    def _title(self, glfw, window, sc) -> None:
        """The window's title: the frame rate, the triangles and the camera, which is what to pass
        to `vkclouds capture --camera/--yaw/--pitch`."""
        ft = self.stats.recent_frame_s()
        x, y, z = (float(v) for v in self.input.pos)
        glfw.set_window_title(
            window,
            f"{self.title} - {1 / ft:.1f} fps, {ft * 1e3:.1f} ms, {self.stats.primitives:,} triangles, "
            f"{sc.width}x{sc.height}, camera {x:.1f},{y:.1f},{z:.1f} yaw {self.input.yaw:.1f} pitch {self.input.pitch:.1f}",
        )

    def _panel(self, ctx, sc, dt: float):
        """The inspector's frame: its edits into the config, and its draw lists (None while
        hidden or without a panel: then the frame is the scene's alone), which the loop records
        as the frame's last step."""
        ins = self.inspector
        if ins is None or not ins.visible:
            return None  # a hidden panel costs nothing: no ImGui frame, no pass
        self.cfg, draw = ins.frame(self.cfg, dt, sc.width, sc.height)
        while ins.requests:
            self._panel_request(ctx, sc, *ins.requests.pop(0))
        if not ins.visible:
            return None
        if self.ui_build != sc.builds:
            if self.ui_pass is not None:
                ctx.wait_idle()
                self.ui_pass.close()
            self.ui_pass = UiPass(ctx, sc.format_name, sc.gen.views, sc.width, sc.height, PRESENT_SRC)
            self.ui_build = sc.builds
            if self.atlas is not None:
                self.ui_pass.upload_atlas(self.atlas)
        if ins.atlas_pending is not None:
            ctx.wait_idle()
            self.atlas, ins.atlas_pending = ins.atlas_pending, None
            self.ui_pass.upload_atlas(self.atlas)
        ins.gpu_ms = {k: v[-1] for k, v in self.stats.gpu_ms.items() if v}
        ins.pass_names = self.stats.last_names or ins.pass_names  # the last frame's steps, as it was timed
        ins.gpu_ms_note = self.stats.unattributed()
        self.last_draw = draw
        return draw

    def _panel_request(self, ctx, sc, what: str, arg: str) -> None:
        """A button of the panel: save the state as a preset, load one (its look; the camera
        and time too), or put the equivalent `vkclouds capture` line on the clipboard. An error
        is the panel's message; the viewer keeps running."""
        glfw = need("glfw", "the viewer")
        ins = self.inspector
        ins.error = ins.message = ""
        try:
            if what == "save":
                write_bytes(arg, preset_text(self.state(sc.width, sc.height), "saved from the vkclouds viewer").encode())
                ins.message = f"saved {arg}"
            elif what == "load":
                loaded = load_preset(arg)
                keep = {s: getattr(loaded, s) for s in ("clouds", "light", "fog", "background")}
                # what needs a new mesh or volume stays as the viewer has it
                c = self.cfg.clouds
                keep["clouds"] = replace(keep["clouds"], radius=c.radius, ring_cell=c.ring_cell, far_radius=c.far_radius)
                self.cfg = replace(self.cfg, **keep).validate()
                cam = Camera.from_config(loaded.camera)
                self.input.pos, self.input.yaw, self.input.pitch = np.array(cam.position, np.float64), cam.yaw, cam.pitch
                self.input.time = loaded.render.time
                ins.message = f"loaded {arg}"
            elif what == "add":
                name = arg.strip()
                if not name:
                    raise ConfigError("a bookmark needs a name")
                mark = Bookmark(name, tuple(float(v) for v in self.input.pos), float(self.input.yaw), float(self.input.pitch), float(self.input.time))
                kept = tuple(b for b in self.cfg.bookmarks if b.name != name)
                self.cfg = replace(self.cfg, bookmarks=(*kept, mark)).validate()
                ins.message = f"bookmarked {name}"
            elif what == "drop":
                self.cfg = replace(self.cfg, bookmarks=tuple(b for b in self.cfg.bookmarks if b.name != arg))
            elif what == "go":
                b = next(b for b in self.cfg.bookmarks if b.name == arg)
                self.input.pos, self.input.yaw, self.input.pitch, self.input.time = np.array(b.position, np.float64), b.yaw, b.pitch, b.time
                ins.message = f"at {arg}"
            elif what == "copy":
                line = capture_command(self.state(sc.width, sc.height))
                glfw.set_clipboard_string(self.window, line)
                ins.message = "copied: " + (line if len(line) < 60 else line[:57] + "...")
                print(line, flush=True)
        except VkcloudsError as exc:
            ins.error = str(exc)

    def _aov_view(self, ctx, sc, mode: str, renderer):
        """The AOV view ``mode`` for this swapchain generation and renderer (the others dropped)."""
        key = (mode, sc.builds, id(renderer))
        if self.aov_view is None or self.aov_key != key:
            ctx.wait_idle()
            if self.aov_view is not None:
                self.aov_view.close()
                self.aov_view = None
            self.aov_view = AovView(
                ctx, self.volume, self.cfg, mode, sc.format_name, sc.gen.views, sc.width, sc.height, PRESENT_SRC, renderer.wireframe
            )
            self.aov_key = key
        return self.aov_view

    def _display_pass(self, ctx, sc):
        """The display pass over this generation of the swapchain (None without a view)."""
        if self.display_lut is None:
            return None
        if self.display_build != sc.builds:
            if self.display is not None:
                ctx.wait_idle()
                self.display.close()
            self.display = DisplayPass(
                ctx, sc.gen.linear, self.display_lut, outputs=sc.gen.views, output_format=sc.format_name, final_layout=PRESENT_SRC
            )
            self.display_build = sc.builds
        return self.display

    def _handle_requests(self, ctx, sc, renderer) -> None:
        ctx.wait_idle()
        if self.input.want_wire is not None:
            if "fillModeNonSolid" not in ctx.features:
                print("wireframe needs fillModeNonSolid, which this device lacks", flush=True)
            else:
                renderer.set_wireframe(not renderer.wireframe)
            self.input.want_wire = None
        if self.input.want_reload:
            self.input.want_reload = False
            try:
                renderer.reload()
                print("shaders reloaded from spirv/", flush=True)
            except VkcloudsError as exc:
                print(f"shader reload failed, keeping the old pipelines: {exc}", flush=True)
        if self.input.want_screenshot:
            self.input.want_screenshot = False
            path = time.strftime("vkclouds-%Y%m%d-%H%M%S.png")
            self.save_screenshot(ctx, sc, renderer, path)

    def save_screenshot(self, ctx, sc, renderer, path: str) -> None:
        """Render the current view offscreen through the same draw path (so the pixels are those of
        `vkclouds capture` with this camera, time, size and MSAA) and write it as PNG."""
        ctx.wait_idle()
        linear = self.display_lut is not None
        fmt = HDR_FORMAT if linear else sc.format_name
        target = OffscreenTarget(ctx, sc.width, sc.height, samples=self.msaa, color_format=fmt, sampled=linear)
        display = target.keep(DisplayPass(ctx, target, self.display_lut)) if linear else None
        cmd = CommandBuffer(ctx)
        try:
            cfg = self.frame_cfg(sc.width, sc.height)
            frame = renderer.prepare(cfg, self.camera(), sc.width, sc.height, slot=0).with_tails(display)
            cmd.begin()
            record_frame(cmd, target, frame)
            cmd.end()
            cmd.submit_and_wait("the screenshot")
            if self.screenshot_ui and self.last_draw is not None and self.atlas is not None and self.inspector.visible:
                # the panel over it, as the window shows it (--screenshot-ui)
                out, fmt_ui, layout = (
                    (display.output, DISPLAY_FORMAT, vk_layout("VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL"))
                    if display is not None
                    else (target.color, fmt, vk_layout("VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL"))
                )
                panel = target.keep(UiPass(ctx, fmt_ui, [out.view], sc.width, sc.height, layout, slots=1))
                panel.upload_atlas(self.atlas)
                panel.record(0, 0, self.last_draw).submit_and_wait("the screenshot's panel")
            img = (display.readback() if display is not None else target.readback())[..., :3]
        finally:
            cmd.close()
            target.close()
        if not linear and sc.format_name.startswith("VK_FORMAT_B8G8R8A8"):
            img = img[..., ::-1]
        write_image(path, np.ascontiguousarray(img))
        print(f"screenshot: {path}", flush=True)


def capture_command(cfg) -> str:
    """The `vkclouds capture` line that renders ``cfg``: its size, sample count, time and camera
    as flags, and every other live parameter that differs from the defaults as --set."""
    base = Config()
    c = cfg.camera
    parts = [
        "vkclouds capture -o clouds.png",
        f"--width {cfg.render.width} --height {cfg.render.height} --msaa {cfg.render.msaa} --time {_exact(cfg.render.time)}",
        f"--camera {','.join(_exact(v) for v in c.position)} --yaw {_exact(c.yaw)} --pitch {_exact(c.pitch)}",
    ]
    for key, _, _ in schema():
        sec, name = key.split(".")
        if sec in ("render", "camera", "noise") or name in ("layers",):
            continue
        v, d = getattr(getattr(cfg, sec), name), getattr(getattr(base, sec), name)
        if v != d:
            parts.append(f"--set {key}={','.join(_exact(x) for x in v) if isinstance(v, tuple) else _exact(v)}")
    return " ".join(parts)


def _exact(v) -> str:
    """A value as the shortest text that reads back to the same number (the command renders
    the viewer's pixels, not a rounded neighbour's)."""
    if isinstance(v, float):
        return repr(float(v)) if v != int(v) or abs(v) >= 1e15 else str(int(v))
    return str(v).lower() if isinstance(v, bool) else str(v)


__all__ = ["Viewer", "HELP", "NoDisplay", "capture_command"]
