"""The viewer's inspector: a Dear ImGui panel (imgui-bundle) generated from the schema
(vkclouds/config.py): one section per table, a slider per number with its range and unit, a
colour picker per sRGB colour, a combo per choice, a toggle per boolean, the doc line as a
tooltip, a reset per parameter and per section; and the frame-time graph. ImGui only builds the
draw lists here (its input fed from the viewer's GLFW callbacks); vkclouds/renderer/ui.py draws
them. Every change is a new config through config.set_value, the parser `--set` uses."""

from __future__ import annotations

import ctypes
import json
import math
import os
import statistics
import time
from collections import deque
from dataclasses import replace

import numpy as np

from vkclouds.config import Config, Layer, schema, set_value, tuning_limits_of
from vkclouds.errors import ConfigError, VkcloudsError
from vkclouds.extras import need
from vkclouds.presets import BUILTIN
from vkclouds.renderer.clouds import PASS_NAMES
from vkclouds.renderer.ui import UiDraw
from vkclouds.scene.layouts import MAX_LAYERS
from vkclouds.weather import load_map

# the sections the panel edits (a change to the noise or the sea's mesh makes the viewer build
# a new volume and renderer: vkclouds/viewer.py)
LIVE_SECTIONS = ("clouds", "light", "fog", "camera", "background", "noise")
# the camera is the viewer's to fly; the layer list is the number keys'
NOT_LIVE = {"camera.position", "camera.look_at", "camera.yaw", "camera.pitch"}
# the keys that name a file, and the check a path typed into the panel passes before it is taken
FILE_KEYS = {"clouds.weather_map": load_map}
VIEWS = ("beauty", "depth", "normal", "mask")  # the window's views: the picture, or a render pass (AOV)
GRAPH_FRAMES = 240  # the frame-time graph: the last this many frames
PANEL_WIDTH = 380.0  # pixels
TEXT_REFRESH_S = 0.25  # the graph's numbers are refreshed this often (and an idle panel built)
QUIET_FRAMES = 4  # ImGui frames built after the last input event
# a test hook: where the panel writes its widgets' rectangles (window pixels), for xdotool to aim at
RECTS_ENV = "VKCLOUDS_UI_RECTS"


class Inspector:
    """ImGui's context and the panel; ``frame()`` builds one frame's draw data."""

    def __init__(self, width: int, height: int, visible: bool = True):
        self.imgui = need("imgui_bundle", "the viewer's inspector").imgui
        im = self.imgui
        self.context = im.create_context()
        io = im.get_io()
        io.set_ini_filename("")  # no imgui.ini beside the user's files
        # ImGui's default, relied on: events that come in one poll (a slow frame's move, press and
        # release) are spread over the next frames, so a button under the move still gets the click
        io.config_input_trickle_event_queue = True
        io.backend_flags |= im.BackendFlags_.renderer_has_textures.value
        io.display_size = (float(width), float(height))
        self.visible = visible
        self.error = ""
        self.cpu_ms: deque[float] = deque(maxlen=GRAPH_FRAMES)
        self.frame_ms: deque[float] = deque(maxlen=GRAPH_FRAMES)
        self.gpu_ms: dict[str, float] = {}  # the last frame's GPU ms per pass (the viewer's timestamps)
        self.pass_names: tuple[str, ...] = (*PASS_NAMES, "ui")  # the frame's steps the viewer times (Frame.steps), in order
        self.gpu_ms_note: str | None = None  # why some steps have no time of their own on this device (FrameStats.unattributed)
        self.atlas_pending: np.ndarray | None = None
        self.rects: dict[str, tuple[float, float, float, float]] = {}  # widget -> screen rectangle (tests)
        self.rows = [(k, spec, d) for k, spec, d in schema() if k.split(".")[0] in LIVE_SECTIONS]
        self.frames = 0
        self.requests: list[tuple[str, str]] = []  # ("save", path), ("load", preset), ("copy", ""): the viewer's to do
        self.preset_path = "vkclouds-preset.toml"
        self.bookmark_name = "view 1"
        self.view = "beauty"  # what the window shows: the picture, or a render pass (VIEWS)
        self.message = ""
        self._lines: tuple[str, ...] | None = None  # the graph's text, refreshed every TEXT_REFRESH_S
        self._lines_at = 0.0
        self.builds = 0  # ImGui frames built (``frames`` counts the panel's frames, some drawn again)
        self._draw: UiDraw | None = None  # the last frame's draw data
        self._since = 0.0  # seconds since the last ImGui frame
        self._quiet = 0  # frames since the last input event
        self._active = False  # a widget was active (dragged, typed into) in the last ImGui frame
        self._shown: tuple = ()  # what the last ImGui frame showed (messages, view, size) ...
        self._shown_cfg: Config | None = None  # ... and of which config
        self._held: set[str] = set()  # the keys ImGui was told are down (let go of when hidden)

    # ------------------------------------------------------------------ input from GLFW
    # Events reach ImGui only while the panel shows: hidden, it builds no frames that would take
    # them from its queue.
    def show(self, visible: bool) -> None:
        """Show or hide the panel. Hiding lets go of the buttons and keys ImGui holds, so a press
        it saw and a release it did not never leave one held when the panel returns."""
        if self.visible and not visible:
            io = self.imgui.get_io()
            for button in range(5):
                io.add_mouse_button_event(button, False)
            for name in self._held:
                io.add_key_event(getattr(self.imgui.Key, name), False)
            self._held.clear()
        if visible and not self.visible:
            self._quiet = 0  # a new ImGui frame first: the last one is as old as the time it was hidden
        self.visible = visible

    def mouse_pos(self, x: float, y: float) -> None:
        if self.visible:
            self.imgui.get_io().add_mouse_pos_event(float(x), float(y))
            self._quiet = 0

    def mouse_button(self, button: int, down: bool) -> None:
        if self.visible and 0 <= button < 5:
            self.imgui.get_io().add_mouse_button_event(button, bool(down))
            self._quiet = 0

    def scroll(self, dx: float, dy: float) -> None:
        if self.visible:
            self.imgui.get_io().add_mouse_wheel_event(float(dx), float(dy))
            self._quiet = 0

    def char(self, codepoint: int) -> None:
        if self.visible:
            self.imgui.get_io().add_input_character(int(codepoint))
            self._quiet = 0

    def key(self, name: str, down: bool) -> None:
        key = getattr(self.imgui.Key, name, None)
        if self.visible and key is not None:
            self.imgui.get_io().add_key_event(key, bool(down))
            (self._held.add if down else self._held.discard)(name)
            self._quiet = 0

    @property
    def wants_mouse(self) -> bool:
        return self.visible and self.imgui.get_io().want_capture_mouse

    @property
    def wants_keyboard(self) -> bool:
        return self.visible and self.imgui.get_io().want_text_input

    # ------------------------------------------------------------------ a frame
    def frame(self, cfg: Config, dt: float, width: int, height: int) -> tuple[Config, UiDraw]:
        """The panel for ``cfg``: the config its widgets leave (unchanged unless the user moved
        one) and the draw data.

        ImGui builds a new frame while there is input (and for QUIET_FRAMES frames after it, as
        ImGui spreads queued events over frames), while a widget is active, when what it shows
        changed (the config, a message, the size) and TEXT_REFRESH_S after the last build (its
        numbers and graph). In between, the last frame's draw data is drawn again: an idle panel
        costs its pass and no ImGui work, which on a CPU device would also take cores from the
        rasteriser."""
        self._since += dt
        self.frames += 1
        shown = (self.message, self.error, self.view, width, height)
        if not (
            self._draw is None
            or self._quiet < QUIET_FRAMES
            or self._active
            or cfg is not self._shown_cfg  # (held, so a new config never has the old one's id)
            or shown != self._shown
            or self.requests
            or self._since >= TEXT_REFRESH_S
        ):
            self._quiet += 1
            self.dump_rects()
            return cfg, self._draw
        self._quiet += 1
        im = self.imgui
        io = im.get_io()
        io.display_size = (float(width), float(height))
        io.delta_time = max(self._since, 1e-4)  # ImGui's clocks (double clicks, tooltips) see the time since its last frame
        self._since = 0.0
        im.new_frame()
        new = self._panel(cfg)
        self._active = im.is_any_item_active() or io.want_text_input
        im.render()
        self.builds += 1
        self.dump_rects()
        self._draw = self._draw_data(width, height)
        self._shown, self._shown_cfg = (self.message, self.error, self.view, width, height), new
        return new, self._draw

    def dump_rects(self, force: bool = False) -> None:
        """The test hook's file (RECTS_ENV), every fifth frame (or now)."""
        path = os.environ.get(RECTS_ENV)
        if path and (force or self.frames % 5 == 0):
            tmp = f"{path}.tmp"
            with open(tmp, "w") as f:
                json.dump({"frames": self.frames, "visible": self.visible, "rects": self.rects}, f)
            os.replace(tmp, path)

    def _panel(self, cfg: Config) -> Config:
        im = self.imgui
        im.set_next_window_pos((8, 8), im.Cond_.first_use_ever.value)
        height = float(im.get_io().display_size.y)
        # as tall as what it shows, up to the window's height (then it scrolls): the scene stays
        # in view beside and below it, and the pass shades no more pixels than the panel needs
        im.set_next_window_size_constraints((PANEL_WIDTH, 0.0), (PANEL_WIDTH, max(200.0, height - 16.0)))
        im.begin("vkclouds", None, im.WindowFlags_.always_auto_resize.value)
        self._graph()
        im.set_next_item_width(160)
        opened = im.begin_combo("view", self.view)
        self._rect("view")
        if opened:
            for name in VIEWS:
                if im.selectable(name, name == self.view)[0]:
                    self.view = name
                self._rect(f"view:{name}")
            im.end_combo()
        self._presets()
        if self.error:
            im.text_colored((1.0, 0.45, 0.35, 1.0), self.error)
        elif self.message:
            im.text_colored((0.55, 0.85, 0.55, 1.0), self.message)
        self._bookmarks(cfg)
        new = cfg
        section = None
        is_open = False
        defaults = Config()
        for key, spec, default in self.rows:
            sec = key.split(".")[0]
            if sec != section:
                section = sec
                is_open = im.collapsing_header(sec)
                self._rect(sec)
                if is_open:
                    im.same_line()
                    if im.small_button(f"reset##{sec}"):
                        new = replace(new, **{sec: getattr(defaults, sec)})
            if not is_open:
                continue
            new = self._widget(new, key, spec, default)
        # the panel as drawn this frame: a widget laid out below its edge (in a section opened a
        # frame before, which the panel grows to a frame or two later) is clipped, not clickable
        (x, y), (w, h) = im.get_window_pos(), im.get_window_size()
        self.rects["panel"] = (x, y, x + w, y + h)
        im.end()
        return new

    def _rect(self, name: str) -> None:
        """The last widget's screen rectangle, for the test hook."""
        im = self.imgui
        self.rects[name] = (*im.get_item_rect_min(), *im.get_item_rect_max())

    def _presets(self) -> None:
        """Save the state as a preset, load a built-in or a file, copy the capture command."""
        im = self.imgui
        from_builtin = getattr(self, "_builtin", 0)
        changed, self.preset_path = im.input_text("##preset path", self.preset_path)
        self._rect("preset_path")
        im.same_line()
        if im.button("save"):
            self.requests.append(("save", self.preset_path))
        self._rect("save")
        im.same_line()
        if im.button("load"):
            self.requests.append(("load", self.preset_path))
        names = list(BUILTIN)
        im.set_next_item_width(160)
        changed, at = im.combo("##builtin", from_builtin, names)
        self._builtin = at
        im.same_line()
        if im.button("load built-in"):
            self.requests.append(("load", names[at]))
        if im.button("copy capture command"):
            self.requests.append(("copy", ""))
        self._rect("copy")

    def _bookmarks(self, cfg: Config) -> None:
        """Named views: go to one, add the current view, drop one (requests for the viewer)."""
        im = self.imgui
        is_open = im.collapsing_header("bookmarks")
        self._rect("bookmarks")
        if not is_open:
            return
        for i, b in enumerate(cfg.bookmarks):
            if im.button(f"{b.name}##go{i}"):
                self.requests.append(("go", b.name))
            self._rect(f"bookmark:{b.name}")
            im.same_line()
            if im.small_button(f"x##drop{i}"):
                self.requests.append(("drop", b.name))
        im.set_next_item_width(200)
        _, self.bookmark_name = im.input_text("##bookmark name", self.bookmark_name)
        self._rect("bookmark_name")
        im.same_line()
        if im.button("add this view"):
            self.requests.append(("add", self.bookmark_name))
        self._rect("add_bookmark")

    def _graph(self) -> None:
        """fps, frame and CPU ms with their graph, and the GPU ms of each pass: always the same
        lines, so the widgets below never move as numbers arrive. The numbers are refreshed four
        times a second (readable, and a median of the last frames costs less than once a frame)."""
        im = self.imgui
        frames = np.fromiter(self.frame_ms, np.float32, len(self.frame_ms)) if self.frame_ms else np.zeros(1, np.float32)
        now = time.monotonic()
        if self._lines is None or now - self._lines_at >= TEXT_REFRESH_S:
            med = statistics.median(self.frame_ms) if self.frame_ms else 0.0
            cpu = statistics.median(self.cpu_ms) if self.cpu_ms else 0.0
            names = self.pass_names  # (three rows of three: a tail and the panel's step included)

            def shown(k):
                return f"{k} {self.gpu_ms[k]:.2f}" if k in self.gpu_ms else f"{k} -"

            rows = ["  ".join(shown(k) for k in names[at : at + 3]) for at in (0, 3, 6)]
            if self.gpu_ms_note:  # (a binning device: the draws are one figure, and the panel says so)
                rows[2] = (rows[2] + "  " if rows[2] else "") + "(the draws: one figure on this device)"
            self._lines = (
                f"{1000.0 / med if med > 0 else 0.0:.1f} fps   frame {med:.2f} ms   cpu {cpu:.2f} ms",
                "GPU ms  " + rows[0],
                "        " + rows[1],
                "        " + rows[2],
            )
            self._lines_at = now
        im.text(self._lines[0])
        im.plot_lines("##frame ms", frames, graph_size=(360, 48), scale_min=0.0, scale_max=max(float(frames.max()) * 1.1, 1.0))
        for line in self._lines[1:]:
            im.text(line)

    def _widget(self, cfg: Config, key: str, spec, default) -> Config:
        im = self.imgui
        value = getattr(getattr(cfg, key.split(".")[0]), key.split(".")[1])
        label = f"{key.split('.')[1]}{f' ({spec.unit})' if spec.unit else ''}##{key}"
        live = key not in NOT_LIVE
        if spec.kind == "layers":
            return self._layers(cfg, value, default)
        if not live:
            im.begin_disabled()
        changed, new = self._edit(key, spec, label, value)
        self._rect(key)
        if im.is_item_hovered():
            im.set_item_tooltip(spec.doc + ("" if live else " (the camera is flown; the layer count is keys 5 and 6)"))
        if not live:
            im.end_disabled()
        if value != default and live:
            im.same_line()
            if im.small_button(f"x##{key}"):
                changed, new = True, default
        if changed and new != value:
            try:
                out = set_value(cfg, key, new, text=False)
                self.error = ""
                return out
            except (ConfigError, VkcloudsError) as exc:
                self.error = str(exc)
        return cfg

    def _edit(self, key: str, spec, label: str, value):
        """The widget of one parameter of ``spec``'s kind: (whether it changed, its new value)."""
        im = self.imgui
        if spec.kind == "bool":
            return im.checkbox(label, bool(value))
        if spec.choices:
            names = [str(c) for c in spec.choices]
            changed, at = im.combo(label, names.index(str(value)) if str(value) in names else 0, names)
            return changed, spec.choices[at]
        if spec.kind == "color":
            changed, rgb = im.color_edit3(label, list(value))
            return changed, tuple(float(x) for x in rgb)
        if spec.kind in ("float", "int"):
            return self._number(label, spec, value)
        if spec.kind in ("vec3", "vec2") and isinstance(value, tuple):
            drag = im.drag_float3 if spec.kind == "vec3" else im.drag_float2
            changed, v = drag(label, list(value), 0.05 if spec.kind == "vec3" else 1.0)
            return changed, tuple(float(x) for x in v)
        if spec.kind == "str":
            # a path (clouds.weather_map): taken on Enter, a file checked before the config takes it
            changed, new = im.input_text(label, str(value), im.InputTextFlags_.enter_returns_true.value)
            if changed and new and key in FILE_KEYS:
                try:
                    FILE_KEYS[key](new)
                except (ConfigError, VkcloudsError) as exc:
                    self.error = str(exc)
                    changed = False
            return changed, new
        im.text(f"{key.split('.')[1]}: {value}")
        return False, value

    def _number(self, label: str, spec, value):
        """A float or int parameter: a slider over its range, or a drag where the range is wide."""
        im = self.imgui
        lo, hi = spec.lo, spec.hi
        if spec.kind == "int":
            if int(hi) - int(lo) <= 1e4:
                return im.slider_int(label, int(value), int(lo), int(hi))
            return im.drag_int(label, int(value))
        if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi) and hi - lo <= 1e4:
            return im.slider_float(label, float(value), float(lo), float(hi), "%.3f")
        return im.drag_float(label, float(value), 0.1)

    def _layers(self, cfg: Config, layers: tuple, default: tuple) -> Config:
        """The noise layers: a tiling and a weight each, one removed, one added (1 to 4; a new
        count is the pipelines specialised for it, from the cache)."""
        im = self.imgui
        im.text("layers (tiling, weight)")
        new = list(layers)
        for i, layer in enumerate(layers):
            lo, hi = tuning_limits_of(Layer, "tiling")
            im.set_next_item_width(140)
            changed_t, tiling = im.slider_float(f"##tiling{i}", float(layer.tiling), lo, min(hi, 16.0), "tiling %.2f")
            self._rect(f"clouds.layers[{i}].tiling")
            im.same_line()
            lo, hi = tuning_limits_of(Layer, "weight")
            im.set_next_item_width(140)
            changed_w, weight = im.slider_float(f"##weight{i}", float(layer.weight), lo, min(hi, 2.0), "weight %.2f")
            if changed_t or changed_w:
                new[i] = Layer(float(tiling), float(weight))
            if len(layers) > 1:
                im.same_line()
                if im.small_button(f"x##layer{i}"):
                    new.pop(i)
                    break
        if len(new) < MAX_LAYERS and im.small_button("add a layer"):
            last = new[-1]
            new.append(Layer(min(64.0, last.tiling * 2.7), last.weight * 0.55))
        self._rect("clouds.layers.add")
        if tuple(new) != tuple(layers):
            try:
                out = replace(cfg, clouds=replace(cfg.clouds, layers=tuple(new))).validate()
                self.error = ""
                return out
            except (ConfigError, VkcloudsError) as exc:
                self.error = str(exc)
        return cfg

    def _draw_data(self, width: int, height: int) -> UiDraw:
        im = self.imgui
        dd = im.get_draw_data()
        for tex in dd.textures:
            if tex.status in (im.ImTextureStatus.want_create, im.ImTextureStatus.want_updates):
                self.atlas_pending = np.array(tex.get_pixels_array(), np.uint8).reshape(tex.height, tex.width, 4)
                tex.set_tex_id(1)
                tex.set_status(im.ImTextureStatus.ok)
            elif tex.status == im.ImTextureStatus.want_destroy:
                tex.set_tex_id(0)
                tex.set_status(im.ImTextureStatus.destroyed)
        vertices, indices, commands = [], [], []
        vbase = ibase = 0
        for dl in dd.cmd_lists:
            nv, ni = dl.vtx_buffer.size(), dl.idx_buffer.size()
            vertices.append(ctypes.string_at(dl.vtx_buffer.data_address(), nv * 20))
            indices.append(np.frombuffer(ctypes.string_at(dl.idx_buffer.data_address(), ni * 4), np.uint32))  # imgui-bundle's ImDrawIdx is 32 bits
            for c in dl.cmd_buffer:
                r = c.clip_rect
                commands.append((r.x, r.y, r.z, r.w, c.elem_count, ibase + c.idx_offset, vbase + c.vtx_offset))
            vbase += nv
            ibase += ni
        idx = np.concatenate(indices) if indices else np.zeros(0, np.uint32)
        return UiDraw(b"".join(vertices), idx, commands, (float(width), float(height)))

    def close(self) -> None:
        if self.context is not None:
            self.imgui.destroy_context(self.context)
            self.context = None
