"""The viewer in a real window on its own Xvfb display, driven with xdotool; validation strict
(VKCLOUDS_VALIDATION=1 from conftest makes the viewer exit 3 on any message)."""

from __future__ import annotations

import os
import re
import select
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from support import ROOT, assert_one_line_error, run_cli

pytestmark = pytest.mark.skipif(not shutil.which("Xvfb") or not shutil.which("xdotool"), reason="needs xvfb and xdotool (.ci/run installs them)")


CAMERA = re.compile(r"camera (-?[\d.]+),(-?[\d.]+),(-?[\d.]+) yaw (-?[\d.]+) pitch (-?[\d.]+) time ([\d.]+); (\d+) frames at (\d+)x(\d+)")


@pytest.fixture(scope="module")
def display():
    """A private Xvfb on a free display number (-displayfd writes it once the server is ready)."""
    r, w = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    buf = b""
    deadline = time.time() + 20
    while not buf.endswith(b"\n") and time.time() < deadline:
        ready, _, _ = select.select([r], [], [], 1.0)
        if ready:
            chunk = os.read(r, 64)
            if not chunk:
                break
            buf += chunk
    os.close(r)
    if not buf.strip():
        proc.kill()
        pytest.fail("Xvfb did not start")
    yield f":{buf.strip().decode()}"
    proc.terminate()
    proc.wait(timeout=10)


def xdo(display, *args, check=True):
    return subprocess.run(
        ["xdotool", *map(str, args)], env={**os.environ, "DISPLAY": display}, capture_output=True, text=True, check=check, timeout=30
    )


def start_viewer(display, *args, ui: bool = False, env=None):
    """The viewer (without its panel unless ``ui``: the panel would take the pointer where these
    tests drag the camera)."""
    env = {**os.environ, "DISPLAY": display, **(env or {})}
    flags = () if ui else ("--no-ui",)
    return subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "view", *flags, *map(str, args)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


TITLE = re.compile(r"fps, .* (\d+)x(\d+), camera (-?[\d.]+),(-?[\d.]+),(-?[\d.]+) yaw (-?[\d.]+) pitch (-?[\d.]+)")


POLL_S = 0.05  # how often a condition is looked at (the waits end on conditions, not on time)


SETTLE_S = 0.3  # after a pointer move (pointer_into)


def wait_until(what: str, cond, timeout: float = 30.0, proc=None):
    deadline = time.time() + timeout
    while time.time() < deadline:
        got = cond()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the viewer exited while waiting for {what}")
        time.sleep(POLL_S)
    if proc is not None:
        proc.kill()  # never leave a window behind for the next test to find
    pytest.fail(f"timed out waiting for {what}")


def title(display, wid) -> str:
    return xdo(display, "getwindowname", wid, check=False).stdout.strip()


def wait_title(display, wid, what: str, pred, proc=None):
    """The window title's numbers (size, camera, yaw, pitch) once ``pred`` holds for them; the
    viewer refreshes its title twice a second once it presents frames."""

    def check():
        m = TITLE.search(title(display, wid))
        if m:
            vals = (int(m[1]), int(m[2]), *(float(m[i]) for i in range(3, 8)))
            return vals if pred(*vals) else None
        return None

    return wait_until(what, check, proc=proc)


def window_id(display, proc, timeout=30.0):
    # this viewer's window (by process id), never a window some earlier test left
    out = wait_until(
        "the viewer window", lambda: xdo(display, "search", "--pid", proc.pid, "--name", "^vkclouds", check=False).stdout.split(), timeout, proc
    )
    wid = out[0]
    wait_title(display, wid, "the first frames", lambda *v: True, proc)  # it presents frames
    return wid


def pointer_into(display, wid, x, y, proc=None):
    """Move the pointer over the window and wait until the X server has it there: without a
    window manager, key events go to the window under the pointer."""
    xdo(display, "mousemove", "--window", wid, x, y)

    def there():
        loc = dict(kv.split(":", 1) for kv in xdo(display, "getmouselocation", check=False).stdout.split() if ":" in kv)
        return loc.get("window") == str(wid)

    wait_until("the pointer over the window", there, proc=proc)
    # and give the viewer a frame or two to take the move before a click: ImGui spreads the
    # events of one poll over the frames that follow (a move, then each press and release), and
    # on a loaded host those frames are slow enough that a double click's two presses land
    # further apart in ImGui's time than its double-click time (the double-click test failed in
    # one of two runs of the viewer tests under two busy loops without this pause)
    time.sleep(SETTLE_S)


class Output:
    """The viewer's stdout (or ``stream`` "stderr"), read in a thread, so a test can wait for a
    line it prints."""

    def __init__(self, proc, stream: str = "stdout"):
        import threading

        self.proc, self.lines, self.stream = proc, [], stream
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in getattr(self.proc, self.stream):
            self.lines.append(line)

    def wait_for(self, text: str, count: int = 1):
        return wait_until(f"{text!r} printed {count} time(s)", lambda: sum(text in ln for ln in self.lines) >= count, proc=self.proc)

    @property
    def text(self) -> str:
        return "".join(self.lines)


def finish(proc, timeout=30, output: Output | None = None):
    try:
        if output is None:
            out, err = proc.communicate(timeout=timeout)
        else:
            proc.wait(timeout=timeout)
            other = (proc.stderr if output.stream == "stdout" else proc.stdout).read()
            output.thread.join(timeout)
            out, err = (output.text, other) if output.stream == "stdout" else (other, output.text)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"the viewer did not exit within {timeout} s")
    assert proc.returncode == 0, (proc.returncode, out, err)
    m = CAMERA.search(out)
    assert m, out
    return m, out, err


def load(path):
    from PIL import Image

    return np.asarray(Image.open(path)).astype(int)


def test_screenshot_matches_capture(display, tmp_path):
    shot, cap = tmp_path / "view.png", tmp_path / "cap.png"
    proc = start_viewer(display, "--frames", "5", "--paused", "--time", "3", "--width", "320", "--height", "180", "--screenshot", shot, "--stats")
    m, out, _ = finish(proc)
    assert re.search(r"median frame [\d.]+ ms = [\d.]+ fps over 3 frames \(wait [\d.]+ ms, acquire .*, cpu [\d.]+ ms\)", out), (
        out
    )  # the first two left out
    assert int(m[7]) == 5 and (int(m[8]), int(m[9])) == (320, 180) and "1x MSAA" in out  # MSAA 1 by default on lavapipe
    proc = run_cli("capture", "-o", cap, "--time", "3", "--width", "320", "--height", "180", "--msaa", "1")
    assert proc.returncode == 0, proc.stderr
    a, b = load(shot), load(cap)
    assert a.shape == b.shape
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8


def test_the_viewer_draws_the_deferred_path_and_times_its_passes(display, tmp_path, ctx):
    """render.shading=deferred in the window: the picture of the forward path, and --stats
    times the geometry pass and the light pass each (on a device that times only whole render
    passes, as two figures that say which steps they sum)."""
    shots = {}
    for shading in ("forward", "deferred"):
        shots[shading] = tmp_path / f"{shading}.png"
        args = ("--frames", "5", "--paused", "--time", "3", "--width", "320", "--height", "180", "--screenshot", shots[shading], "--stats")
        _, out, _ = finish(start_viewer(display, *args, "--set", f"render.shading={shading}"))
        if shading == "deferred":
            line = next(ln for ln in out.splitlines() if ln.startswith("median GPU ms per pass"))
            passes = dict(re.findall(r"(\w+(?: pass)?) ([\d.]+)", line.split(":", 1)[1]))
            if ctx.is_cpu:
                assert {"geometry pass", "light pass"} <= set(passes) and "render pass" not in passes, line
                assert "the sum of light, background, finish is 'light pass'" in out, out
            else:
                assert {"geometry", "light"} <= set(passes), line
    a, b = load(shots["forward"]), load(shots["deferred"])
    assert a.shape == b.shape == (180, 320, 3)
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8


def test_the_viewer_draws_the_ring_cell_it_is_given(display, tmp_path):
    """--set clouds.ring_cell=2 reaches the viewer's sea mesh: its screenshot is the capture of
    the same, not the default's."""
    shot, cap, cap2 = tmp_path / "view.png", tmp_path / "cap.png", tmp_path / "cap2.png"
    size = ("--time", "3", "--width", "320", "--height", "180")
    proc = start_viewer(display, "--frames", "3", "--paused", *size, "--screenshot", shot, "--set", "clouds.ring_cell=2")
    finish(proc)
    assert run_cli("capture", "-o", cap, *size, "--msaa", "1", "--set", "clouds.ring_cell=2").returncode == 0
    assert run_cli("capture", "-o", cap2, *size, "--msaa", "1").returncode == 0
    a, b, c = load(shot), load(cap), load(cap2)
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8
    assert np.abs(a - c).mean() > 1.0


def test_an_ocio_view_in_the_window_and_its_screenshot(display, tmp_path):
    """With --view the window draws into a half-float target and presents through the display
    pass (a UNORM swapchain); the screenshot is the capture with the same view."""
    pytest.importorskip("PyOpenColorIO")
    view = "ACES 2.0 - SDR 100 nits (Rec.709)"
    shot, cap, plain = tmp_path / "view.png", tmp_path / "cap.png", tmp_path / "plain.png"
    proc = start_viewer(
        display, "--frames", "5", "--paused", "--time", "3", "--width", "320", "--height", "180", "--screenshot", shot, "--view", view
    )
    finish(proc)
    for out, extra in ((cap, ["--view", view]), (plain, [])):
        proc = run_cli("capture", "-o", out, "--time", "3", "--width", "320", "--height", "180", "--msaa", "1", *extra)
        assert proc.returncode == 0, proc.stderr
    a, b, c = load(shot), load(cap), load(plain)
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8
    assert np.abs(a - c).mean() > 5  # and it is not the sRGB picture


def test_keys_move_and_turn_the_camera(display, tmp_path):
    shot = tmp_path / "moved.png"
    proc = start_viewer(display, "--paused", "--time", "2", "--width", "320", "--height", "180", "--screenshot", shot)
    wid = window_id(display, proc)
    pointer_into(display, wid, 160, 90, proc)
    xdo(display, "keydown", "--window", wid, "w")
    wait_title(display, wid, "W to fly forward", lambda w, h, x, y, z, yaw, pitch: z < -2.5, proc)
    xdo(display, "keyup", "--window", wid, "w")
    xdo(display, "mousedown", 3)  # real (XTEST) events, ordered with the real pointer motion below
    for _ in range(8):
        xdo(display, "mousemove_relative", "--sync", "--", 15, 0)
    xdo(display, "mouseup", 3)
    wait_title(display, wid, "a right drag to turn right", lambda w, h, x, y, z, yaw, pitch: yaw > 5.0, proc)
    xdo(display, "key", "--window", wid, "Escape")
    m, out, err = finish(proc)
    x, y, z, yaw, pitch = (float(m[i]) for i in range(1, 6))
    # W flies along the view direction: yaw 0 looks down -z, pitch -12.5 slightly down
    assert z < -2.0 and abs(x) < 1.0 and y < 13.0, out
    assert yaw > 5.0 and abs(pitch + 12.53) < 0.5, out  # dragging right turns right
    # and the screenshot is the capture from the reported camera
    cap = tmp_path / "cap.png"
    proc = run_cli(
        "capture",
        "-o",
        cap,
        "--width",
        "320",
        "--height",
        "180",
        "--msaa",
        "1",
        "--time",
        m[6],
        "--camera",
        f"{x},{y},{z}",
        "--yaw",
        yaw,
        "--pitch",
        pitch,
    )
    assert proc.returncode == 0, proc.stderr
    assert np.abs(load(shot) - load(cap)).mean() < 1.5
    start = tmp_path / "start.png"
    run_cli("capture", "-o", start, "--width", "320", "--height", "180", "--msaa", "1", "--time", m[6])
    assert np.abs(load(shot) - load(start)).mean() > 5  # it did move


def test_resize_keeps_rendering_at_the_new_size(display):
    proc = start_viewer(display, "--width", "320", "--height", "180")
    wid = window_id(display, proc)
    xdo(display, "windowsize", wid, 400, 300)
    wait_title(display, wid, "frames at 400x300", lambda w, h, *rest: (w, h) == (400, 300), proc)
    pointer_into(display, wid, 50, 50, proc)
    xdo(display, "key", "--window", wid, "Escape")
    m, out, err = finish(proc)
    assert (int(m[8]), int(m[9])) == (400, 300), out
    assert "validation" not in err.lower()


def test_no_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "vkclouds", "view", "--frames", "1"], env=env, capture_output=True, text=True)
    assert_one_line_error(proc, 2, ["no display", "vkclouds capture"])


def test_tuning_keys_wireframe_screenshot_and_reload(display, tmp_path):
    """F, P, R (a good and a broken reload), H and the tuning keys, then Esc: all clean."""
    spirv = tmp_path / "spirv"
    shutil.copytree(ROOT / "spirv", spirv)
    env = {**os.environ, "DISPLAY": display, "VKCLOUDS_SPIRV_DIR": str(spirv)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "view", "--width", "320", "--height", "180"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    output = Output(proc)
    wid = window_id(display, proc)
    pointer_into(display, wid, 100, 100, proc)
    for i, key in enumerate(("2", "2", "6", "8")):
        xdo(display, "key", "--window", wid, key)
        output.wait_for("displacement ", i + 1)  # each tuning key prints the new values
    for key, printed in (("h", "W/A/S/D"), ("f", None), ("p", "screenshot: ")):
        xdo(display, "key", "--window", wid, key)
        if printed:
            output.wait_for(printed)
    xdo(display, "key", "--window", wid, "r")
    output.wait_for("shaders reloaded from spirv/")
    (spirv / "clouds.frag.spv").write_bytes(b"not spir-v at all")  # a broken rebuild
    xdo(display, "key", "--window", wid, "r")
    output.wait_for("shader reload failed")
    xdo(display, "key", "--window", wid, "Escape")
    m, out, err = finish(proc, output=output)
    assert "displacement 18 m" in out and "3 layer(s)" in out and "edge target 28.8 px" in out, out
    assert "W/A/S/D" in out  # H printed the help
    assert "shaders reloaded from spirv/" in out
    assert "shader reload failed, keeping the old pipelines" in out and "not a SPIR-V module" in out
    shots = list(tmp_path.glob("vkclouds-*.png"))
    assert len(shots) == 1 and load(shots[0]).shape == (180, 320, 3)


def test_no_usable_device_is_the_device_report(display):
    env = {**os.environ, "DISPLAY": display, "VKCLOUDS_GPU": "nonesuch"}
    proc = subprocess.run([sys.executable, "-m", "vkclouds", "view", "--frames", "1"], env=env, capture_output=True, text=True, timeout=60)
    line = assert_one_line_error(proc, 2, ["nonesuch", "(devices: "])
    assert "Traceback" not in line


PRESET_RENDER = """[render]
width = 320
height = 180
msaa = 1
time = 2.5

[camera]
position = [3.0, 40.0, 2.0]
yaw = 20.0
pitch = -30.0
look_at = "none"
fov = 50.0
"""


def test_a_presets_render_and_camera_reach_the_window(display, tmp_path):
    """view --preset: the preset's [render] (size, samples, time) and [camera] hold unless a flag
    is given (no flag has a default of its own)."""
    preset = tmp_path / "p.toml"
    preset.write_text(PRESET_RENDER)
    proc = start_viewer(display, "--preset", preset, "--frames", "3", "--paused")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "3 frames at 320x180, 1x MSAA" in out and "time 2.500" in out, out
    assert "camera 3.000,40.000,2.000 yaw 20.00 pitch -30.00" in out, out
    proc = start_viewer(display, "--preset", preset, "--frames", "2", "--paused", "--width", "200", "--time", "1")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "2 frames at 200x180, 1x MSAA" in out and "time 1.000" in out, out


def test_save_preset_round_trips_to_capture(display, tmp_path):
    """view --save-preset writes the state on exit; `capture --preset` of it is the viewer's
    screenshot (the tuned parameter, the camera moved by a key, the time, the sample count)."""
    shot, preset, cap = tmp_path / "view.png", tmp_path / "saved.toml", tmp_path / "cap.png"
    proc = start_viewer(
        display,
        "--frames",
        "4",
        "--paused",
        "--time",
        "2.5",
        "--width",
        "240",
        "--height",
        "135",
        "--set",
        "clouds.displacement=9",
        "--camera",
        "3,20,5",
        "--yaw",
        "25",
        "--pitch",
        "-20",
        "--screenshot",
        shot,
        "--save-preset",
        preset,
    )
    finish(proc)
    text = preset.read_text()
    assert "displacement = 9.0" in text and "time = 2.5" in text
    proc = run_cli("capture", "--preset", preset, "-o", cap)
    assert proc.returncode == 0, proc.stderr
    a, b = load(shot), load(cap)
    assert a.shape == b.shape == (135, 240, 3)
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8


def ui_rects(path):
    """What the inspector last wrote of its widgets (VKCLOUDS_UI_RECTS), or None."""
    import json

    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def shown_rect(rects, name: str, proc, what: str = "") -> list:
    """The panel's widget ``name`` (window pixels), once the test hook has it inside the panel as
    drawn: a widget laid out below the panel's edge (a section opened a frame before) is clipped
    until the panel grows to it a frame or two later, and a click there misses it (on a loaded
    host the test saw the new rectangle before the panel had grown)."""

    def inside():
        got = (ui_rects(rects) or {}).get("rects", {})
        w, panel = got.get(name), got.get("panel")
        return w if w and panel and panel[1] <= w[1] and w[3] <= panel[3] else None

    return wait_until(what or name, inside, proc=proc)


def widget_centre(rects, name: str, proc) -> tuple[int, int]:
    """The centre of the panel's widget ``name`` (window pixels), once it is shown (shown_rect)."""
    r = shown_rect(rects, name, proc)
    return int((r[0] + r[2]) / 2), int((r[1] + r[3]) / 2)


def test_the_inspector_slider_changes_the_light_and_the_saved_preset_renders_it(display, tmp_path):
    """Open the inspector's light section and click a quarter of the way along the sun
    elevation slider: the saved preset holds that elevation, `capture --preset` of it is the
    viewer's screenshot (which leaves the panel out), and it is another picture than the
    default elevation's. Tab then hides the panel."""
    shot, preset, cap, base = tmp_path / "view.png", tmp_path / "saved.toml", tmp_path / "cap.png", tmp_path / "base.png"
    rects = tmp_path / "rects.json"
    args = ("--paused", "--time", "2", "--width", "640", "--height", "400", "--screenshot", shot, "--save-preset", preset)
    proc = start_viewer(display, *args, ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    output = Output(proc)
    wid = window_id(display, proc)
    header = shown_rect(rects, "light", proc, "the light section's header")
    pointer_into(display, wid, int((header[0] + header[2]) / 2), int((header[1] + header[3]) / 2), proc)
    xdo(display, "click", "--window", wid, 1)
    slider = shown_rect(rects, "light.sun_elevation", proc, "the sun elevation slider")
    x0, y0, x1, y1 = slider
    pointer_into(display, wid, int(x0 + 0.25 * (x1 - x0)), int((y0 + y1) / 2), proc)
    xdo(display, "click", "--window", wid, 1)
    seen = ui_rects(rects)["frames"]
    wait_until("frames after the click", lambda: ui_rects(rects)["frames"] >= seen + 10, proc=proc)

    def centre(name):
        return widget_centre(rects, name, proc)

    # type a path into the panel's field and save the state there
    panel_preset = tmp_path / "panel.toml"
    pointer_into(display, wid, *centre("preset_path"), proc)
    xdo(display, "click", "--window", wid, 1)
    xdo(display, "key", "--window", wid, "--delay", "30", "End", *["BackSpace"] * 30)  # the field's default path out
    xdo(display, "type", "--window", wid, "--delay", "20", str(panel_preset))
    pointer_into(display, wid, *centre("save"), proc)
    xdo(display, "click", "--window", wid, 1)
    wait_until("the panel's preset", panel_preset.exists, proc=proc)
    # and the equivalent capture command (on the clipboard, and printed)
    pointer_into(display, wid, *centre("copy"), proc)
    xdo(display, "click", "--window", wid, 1)
    output.wait_for("vkclouds capture -o clouds.png")
    pointer_into(display, wid, 600, 380, proc)  # off the panel: the keys are the viewer's
    xdo(display, "key", "--window", wid, "Tab")
    wait_until("the panel hidden", lambda: ui_rects(rects)["visible"] is False, proc=proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc, output=output)
    import shlex
    import tomllib

    elevation = tomllib.loads(preset.read_text())["light"]["sun_elevation"]
    assert tomllib.loads(panel_preset.read_text())["light"]["sun_elevation"] == elevation
    line = next(ln for ln in output.lines if ln.startswith("vkclouds capture"))
    assert f"--set light.sun_elevation={elevation:g}"[:28] in line, line
    command = tmp_path / "command.png"
    words = shlex.split(line)[1:]
    words[words.index("-o") + 1] = str(command)
    assert run_cli(*words).returncode == 0
    assert -60.0 < elevation < -10.0, elevation  # a quarter of the item, which holds the label too: below the horizon
    assert run_cli("capture", "--preset", preset, "-o", cap).returncode == 0
    assert run_cli("capture", "--preset", preset, "--set", "light.sun_elevation=30", "-o", base).returncode == 0
    a, b, c, d = load(shot), load(cap), load(base), load(command)
    assert a.shape == b.shape == d.shape == (400, 640, 3)
    assert np.abs(a - b).mean() < 0.5 and np.abs(a - b).max() <= 8
    assert np.abs(a - d).mean() < 0.5 and np.abs(a - d).max() <= 8  # the copied command renders it too
    assert np.abs(a - c).mean() > 5.0  # the slider changed the light


def test_no_ui_starts_without_the_panel_and_stats_time_every_pass(display, tmp_path, ctx):
    """--no-ui: no panel drawn; --stats names the GPU time of every pass (timestamps), with the
    panel's among them only when it is drawn. On a device that rasterises a render pass's draws
    at its end (llvmpipe), the draws are one figure, the render pass's, and --stats says why."""
    rects = tmp_path / "rects.json"
    args = ("--frames", "12", "--paused", "--width", "160", "--height", "90", "--stats")
    _, out, _ = finish(start_viewer(display, *args, ui=False, env={"VKCLOUDS_UI_RECTS": str(rects)}))
    assert not rects.exists()
    lines = out.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("median GPU ms per pass"))
    passes = dict(re.findall(r"(\w+(?: pass)?) ([\d.]+)", lines[at].split(":", 1)[1]))
    if ctx.is_cpu:
        assert set(passes) == {"cull", "slices", "render pass"} and float(passes["render pass"]) > 0, lines[at]
        assert lines[at + 1].strip() == (
            f"(not timed one by one on {ctx.device_name}, which rasterises a render pass's draws at its end; "
            "the sum of objects, sea, sky, background, finish is 'render pass')"
        ), lines[at + 1]
    else:
        assert set(passes) == {"cull", "slices", "objects", "sea", "sky", "background", "finish"} and sum(map(float, passes.values())) > 0
    _, out, _ = finish(start_viewer(display, *args, ui=True))
    line = next(ln for ln in out.splitlines() if ln.startswith("median GPU ms per pass"))
    assert " ui " in line and ", ui " in line and "ui " in out.split("median frame")[1].split(")")[0]


def test_tab_shows_the_panel_that_no_ui_started_without(display, tmp_path):
    """--no-ui starts with the panel hidden (no ImGui frame: the test hook writes nothing); Tab
    shows it, and it builds frames from then on; Tab twice more and Escape still quits."""
    rects = tmp_path / "rects.json"
    proc = start_viewer(display, "--paused", "--width", "320", "--height", "200", ui=False, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)
    time.sleep(0.5)  # frames without it
    assert ui_rects(rects) is None
    pointer_into(display, wid, 310, 190, proc)
    xdo(display, "key", "--window", wid, "Tab")
    shown = wait_until("the panel's frames", lambda: (r := ui_rects(rects)) and r["visible"] and r["frames"] >= 10 and r, proc=proc)
    assert "clouds" in shown["rects"] and shown["rects"]["clouds"][2] > shown["rects"]["clouds"][0]
    # hidden and shown again: Tab is the viewer's, never ImGui's (which would take it to focus
    # the preset path's field, and then Escape with it)
    xdo(display, "key", "--window", wid, "Tab")
    wait_until("the panel hidden", lambda: ui_rects(rects)["visible"] is False, proc=proc)
    xdo(display, "key", "--window", wid, "Tab")
    wait_until("the panel shown", lambda: ui_rects(rects)["visible"] is True, proc=proc)
    time.sleep(0.5)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc)


@pytest.mark.parametrize(
    "fake, line",
    [
        (
            'raise ModuleNotFoundError("No module named \'imgui_bundle\'", name="imgui_bundle")\n',
            "vkclouds: note: no inspector panel: the viewer's inspector needs imgui-bundle, which is not installed: pip install 'vkclouds[ui]'",
        ),
        (
            'raise OSError("libimgui.so: cannot open shared object file")\n',
            "vkclouds: note: no inspector panel: the viewer's inspector needs imgui-bundle, which is installed but cannot be imported "
            "(OSError: libimgui.so: cannot open shared object file): pip install --force-reinstall 'vkclouds[ui]'",
        ),
    ],
    ids=["missing", "broken"],
)
def test_without_imgui_bundle_the_viewer_says_so_once_and_runs(display, tmp_path, fake, line):
    """imgui-bundle missing, or installed but failing its import: one line on stderr naming the
    extra (a notice, not the command's output; it went to stdout before, and a broken package
    was an internal error), and the window renders on without a panel; Tab says it again
    instead of showing one."""
    fake_dir = tmp_path / "site" / "imgui_bundle"
    fake_dir.mkdir(parents=True)
    (fake_dir / "__init__.py").write_text(fake)
    path = os.pathsep.join(p for p in (str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")) if p)
    proc = start_viewer(display, "--paused", "--width", "160", "--height", "90", "--stats", ui=True, env={"PYTHONPATH": path})
    output = Output(proc, "stderr")
    wid = window_id(display, proc)
    output.wait_for(line)
    pointer_into(display, wid, 150, 80, proc)
    xdo(display, "key", "--window", wid, "Tab")
    output.wait_for(line, count=2)
    xdo(display, "key", "--window", wid, "Escape")
    _, out, err = finish(proc, output=output)
    assert [ln for ln in err.splitlines() if "imgui" in ln] == [line, line], err  # one line each time, no traceback
    assert "imgui" not in out and "Traceback" not in err
    assert "median GPU ms per pass" in out and ", ui " not in out  # it rendered, with no panel pass


def test_a_bookmark_added_in_the_panel_is_saved_with_the_preset(display, tmp_path):
    """Open the bookmarks section, name the view, add it: the preset saved on exit holds it
    with the viewer's camera and time, and `capture --bookmark` of it renders the screenshot."""
    preset, shot, cap, rects = tmp_path / "saved.toml", tmp_path / "view.png", tmp_path / "cap.png", tmp_path / "rects.json"
    args = ("--paused", "--time", "1.5", "--width", "480", "--height", "300", "--camera", "2,18,4", "--yaw", "15", "--pitch", "-20")
    proc = start_viewer(display, *args, "--save-preset", preset, "--screenshot", shot, ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)

    def centre(name):
        return widget_centre(rects, name, proc)

    pointer_into(display, wid, *centre("bookmarks"), proc)
    xdo(display, "click", "--window", wid, 1)
    pointer_into(display, wid, *centre("bookmark_name"), proc)
    xdo(display, "click", "--window", wid, 1)
    xdo(display, "key", "--window", wid, "--delay", "30", "End", *["BackSpace"] * 8)  # the field's "view 1" out
    xdo(display, "type", "--window", wid, "--delay", "30", "ridge")
    pointer_into(display, wid, *centre("add_bookmark"), proc)
    xdo(display, "click", "--window", wid, 1)
    # listed in the panel (perhaps below its edge: this window is short)
    wait_until("the bookmark listed", lambda: (ui_rects(rects) or {}).get("rects", {}).get("bookmark:ridge"), proc=proc)
    pointer_into(display, wid, 470, 290, proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc)
    import tomllib

    marks = tomllib.loads(preset.read_text())["bookmarks"]
    assert [m["name"] for m in marks] == ["ridge"]
    assert marks[0]["position"] == [2.0, 18.0, 4.0] and marks[0]["yaw"] == 15.0 and marks[0]["time"] == 1.5
    assert run_cli("capture", "--preset", preset, "--bookmark", "ridge", "-o", cap).returncode == 0
    a, b = load(shot), load(cap)
    assert a.shape == b.shape and np.abs(a - b).mean() < 0.5


def test_a_noise_change_in_the_panel_rebuilds_the_volume(display, tmp_path):
    """Toggling noise.invert in the panel builds a new noise volume and renderer while the viewer
    runs; the saved preset has it and `capture --preset` of it is the viewer's screenshot."""
    preset, shot, cap, rects = tmp_path / "saved.toml", tmp_path / "view.png", tmp_path / "cap.png", tmp_path / "rects.json"
    args = ("--paused", "--time", "1", "--width", "640", "--height", "560", "--save-preset", preset, "--screenshot", shot)
    proc = start_viewer(display, *args, ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    output = Output(proc)
    wid = window_id(display, proc)

    def centre(name):
        return widget_centre(rects, name, proc)

    pointer_into(display, wid, *centre("noise"), proc)
    xdo(display, "click", "--window", wid, 1)
    x, y = centre("noise.invert")
    r = ui_rects(rects)["rects"]["noise.invert"]
    pointer_into(display, wid, int(r[0]) + 8, y, proc)  # the box, left of its label
    xdo(display, "click", "--window", wid, 1)
    output.wait_for("rebuilt the noise volume")
    pointer_into(display, wid, 630, 550, proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc, output=output)
    assert "invert = true" in preset.read_text()
    assert run_cli("capture", "--preset", preset, "-o", cap).returncode == 0
    a, b = load(shot), load(cap)
    assert a.shape == b.shape and np.abs(a - b).mean() < 0.5


def test_a_number_typed_into_a_slider_is_the_value(display, tmp_path):
    """A double click turns a number's widget into a field: the number typed there is the
    parameter's value in the preset saved on exit."""
    preset, rects = tmp_path / "saved.toml", tmp_path / "rects.json"
    args = ("--paused", "--width", "640", "--height", "560", "--save-preset", preset)
    proc = start_viewer(display, *args, ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)

    def rect(name):
        return shown_rect(rects, name, proc)

    r = rect("fog")
    pointer_into(display, wid, int((r[0] + r[2]) / 2), int((r[1] + r[3]) / 2), proc)
    xdo(display, "click", "--window", wid, 1)
    r = rect("fog.start")
    pointer_into(display, wid, int(r[0] + 40), int((r[1] + r[3]) / 2), proc)
    xdo(display, "click", "--window", wid, "--repeat", 2, "--delay", 80, 1)  # the field opens with its text selected
    xdo(display, "type", "--window", wid, "--delay", "20", "123.5")
    xdo(display, "key", "--window", wid, "Return")
    seen = ui_rects(rects)["frames"]
    wait_until("frames after typing", lambda: ui_rects(rects)["frames"] >= seen + 10, proc=proc)
    pointer_into(display, wid, 630, 550, proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc)
    import tomllib

    assert tomllib.loads(preset.read_text())["fog"]["start"] == 123.5


def test_screenshot_ui_puts_the_panel_over_the_screenshot(display, tmp_path):
    """--screenshot-ui: the panel is over the screenshot's top left, and the rest is the picture
    `capture` renders; without it the panel is never in a screenshot."""
    shot, cap = tmp_path / "view.png", tmp_path / "cap.png"
    size = ("--width", "640", "--height", "400")
    finish(start_viewer(display, "--frames", "8", "--paused", "--time", "1", *size, "--screenshot", shot, "--screenshot-ui", ui=True))
    assert run_cli("capture", "--time", "1", *size, "--msaa", "1", "-o", cap).returncode == 0
    a, b = load(shot), load(cap)
    assert np.abs(a[20:300, 20:360] - b[20:300, 20:360]).mean() > 20  # the panel
    assert np.abs(a[:, 420:] - b[:, 420:]).mean() < 0.5  # the sky and sea beside it


def test_layers_added_in_the_panel_are_drawn_and_saved(display, tmp_path):
    """The clouds section's "add a layer": a third layer, drawn at once (the pipelines for three
    layers), saved with the preset, and `capture --preset` renders the screenshot."""
    preset, shot, cap, rects = tmp_path / "saved.toml", tmp_path / "view.png", tmp_path / "cap.png", tmp_path / "rects.json"
    args = ("--paused", "--time", "1", "--width", "640", "--height", "700", "--save-preset", preset, "--screenshot", shot)
    proc = start_viewer(display, *args, ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)

    def centre(name):
        return widget_centre(rects, name, proc)

    pointer_into(display, wid, *centre("clouds"), proc)
    xdo(display, "click", "--window", wid, 1)
    pointer_into(display, wid, *centre("clouds.layers.add"), proc)
    xdo(display, "click", "--window", wid, 1)
    centre("clouds.layers[2].tiling")
    pointer_into(display, wid, 630, 690, proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc)
    import tomllib

    layers = tomllib.loads(preset.read_text())["clouds"]["layers"]
    assert len(layers) == 3 and layers[2]["tiling"] > layers[1]["tiling"]
    assert run_cli("capture", "--preset", preset, "-o", cap).returncode == 0
    a, b = load(shot), load(cap)
    assert a.shape == b.shape and np.abs(a - b).mean() < 0.5


def test_the_mask_view_shows_the_render_pass_in_the_window(display, tmp_path):
    """The panel's "view" combo set to mask: the window shows the mask pass (the sea red, the
    sky black), read back from the X server; the depth view's sky is black and its sea grey."""
    from PIL import ImageGrab

    rects = tmp_path / "rects.json"
    proc = start_viewer(display, "--paused", "--width", "640", "--height", "400", ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)
    seen = {}
    for choice in ("mask", "depth"):
        r = shown_rect(rects, "view", proc, "the view combo")
        x, y = int(r[0] + 20), int((r[1] + r[3]) / 2)
        pointer_into(display, wid, x, y, proc)
        at = ui_rects(rects)["frames"]
        wait_until("the pointer seen", lambda at=at: ui_rects(rects)["frames"] >= at + 6, proc=proc)
        xdo(display, "click", "--window", wid, 1)
        at = ui_rects(rects)["frames"]
        wait_until("the popup open", lambda at=at: ui_rects(rects)["frames"] >= at + 6, proc=proc)
        row = wait_until(f"the {choice} row", lambda c=choice: ui_rects(rects)["rects"].get(f"view:{c}"), proc=proc)
        pointer_into(display, wid, int((row[0] + row[2]) / 2), int((row[1] + row[3]) / 2), proc)
        at = ui_rects(rects)["frames"]
        wait_until("the pointer on the row", lambda at=at: ui_rects(rects)["frames"] >= at + 6, proc=proc)
        xdo(display, "click", "--window", wid, 1)
        at = ui_rects(rects)["frames"]
        wait_until("frames in the new view", lambda at=at: ui_rects(rects)["frames"] >= at + 10, proc=proc)
        img = np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB")).astype(int)[:400, :640]
        seen[choice] = img
    pointer_into(display, wid, 630, 390, proc)
    xdo(display, "key", "--window", wid, "Escape")
    finish(proc)
    mask, depth = seen["mask"], seen["depth"]
    sky, sea = (slice(5, 60), slice(450, 630)), (slice(300, 395), slice(450, 630))
    assert mask[sky].max() < 10  # nothing there: every channel 0
    assert mask[sea][..., 0].mean() > 200 and mask[sea][..., 1:].mean() < 20  # the sea: red
    assert depth[sky].max() < 10 and 60 < depth[sea].mean() < 250  # grey falling with distance
    assert np.abs(depth[sea][..., 0] - depth[sea][..., 2]).mean() < 3  # grey, not tinted


def test_stats_compare_the_panel_open_and_closed_in_one_run(display, tmp_path):
    """Tab halfway through one run: --stats prints the CPU and GPU medians of the frames with
    the panel open and of those with it closed."""
    rects = tmp_path / "rects.json"
    proc = start_viewer(display, "--paused", "--width", "320", "--height", "200", "--stats", ui=True, env={"VKCLOUDS_UI_RECTS": str(rects)})
    wid = window_id(display, proc)
    at = wait_until("panel frames", lambda: (ui_rects(rects) or {}).get("frames", 0) >= 20, proc=proc)
    pointer_into(display, wid, 310, 190, proc)
    xdo(display, "key", "--window", wid, "Tab")
    wait_until("the panel hidden", lambda: ui_rects(rects)["visible"] is False, proc=proc)
    time.sleep(1.0)  # frames with it closed
    xdo(display, "key", "--window", wid, "Escape")
    _, out, _ = finish(proc)
    assert at
    found = {m[0]: m for m in re.findall(r"panel (open|closed): cpu ([\d.]+) ms, GPU frame ([\d.]+) ms over (\d+) frames", out)}
    assert set(found) == {"open", "closed"}, out
    assert all(int(m[3]) > 3 and float(m[2]) > 0 for m in found.values()), out
    own = re.search(r"panel open: .* frames, the panel's pass ([\d.]+) ms", out)
    assert own and 0 < float(own[1]) < float(found["open"][2]), out  # its own pass, a part of the open frame
    assert "the panel's pass" not in out.split("panel closed")[1], out
