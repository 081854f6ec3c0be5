"""The inspector's frames without a window or a device: when ImGui builds a new frame, and what
the panel keeps of input while it is hidden (vkclouds/inspector.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vkclouds.config import Config  # noqa: E402
from vkclouds.inspector import QUIET_FRAMES, TEXT_REFRESH_S, Inspector  # noqa: E402

pytest.importorskip("imgui_bundle")


W, H = 640, 360


@pytest.fixture
def ins():
    panel = Inspector(W, H)
    yield panel
    panel.close()


def frames(ins, cfg, n, dt):
    return [ins.frame(cfg, dt, W, H)[1] for _ in range(n)]


def test_an_idle_panel_builds_four_frames_a_second_and_draws_the_last_between(ins):
    cfg = Config()
    frames(ins, cfg, QUIET_FRAMES + 2, 0.001)  # the first build and its quiet frames
    start = ins.builds
    draws = frames(ins, cfg, 200, 0.01)  # two seconds
    built = ins.builds - start
    assert 2 * (1 / TEXT_REFRESH_S) - 1 <= built <= 2 * (1 / TEXT_REFRESH_S) + 1, built
    assert len({id(d) for d in draws}) in (built, built + 1)  # the frames between draw the last draw data again
    assert ins.frames >= 200 + QUIET_FRAMES + 2  # the test hook's frame count counts them all


def test_input_a_new_config_and_a_message_build_at_once(ins):
    cfg = Config()
    frames(ins, cfg, QUIET_FRAMES + 2, 0.001)
    for change in (
        lambda: ins.mouse_pos(100.0, 120.0),
        lambda: ins.mouse_button(0, False),
        lambda: ins.scroll(0.0, -1.0),
        lambda: ins.key("left_arrow", False),
        lambda: ins.char(ord("x")),
        lambda: setattr(ins, "message", "saved"),
    ):
        frames(ins, cfg, QUIET_FRAMES + 2, 0.001)  # quiet again
        before = ins.builds
        change()
        frames(ins, cfg, 1, 0.001)
        assert ins.builds == before + 1
    before = ins.builds
    ins.frame(replace(cfg, fog=replace(cfg.fog, start=cfg.fog.start + 1.0)), 0.001, W, H)
    assert ins.builds == before + 1  # the values it shows changed
    before = ins.builds
    ins.frame(cfg, 0.001, W, H + 10)
    assert ins.builds == before + 1  # a new size


def test_hiding_lets_go_of_what_imgui_holds_and_ignores_input(ins):
    cfg = Config()
    frames(ins, cfg, 2, 0.01)
    ins.mouse_button(0, True)
    ins.key("left_ctrl", True)
    frames(ins, cfg, QUIET_FRAMES, 0.01)
    io = ins.imgui.get_io()
    assert io.mouse_down[0] and ins.imgui.is_key_down(ins.imgui.Key.left_ctrl)  # held
    ins.show(False)
    ins.mouse_button(1, True)  # hidden: not ImGui's
    ins.show(True)
    frames(ins, cfg, QUIET_FRAMES, 0.01)
    assert not io.mouse_down[0] and not io.mouse_down[1]
    assert not ins.imgui.is_key_down(ins.imgui.Key.left_ctrl)


def test_a_click_that_comes_with_the_pointers_move_presses_the_button(ins):
    """A slow frame can hand the panel the pointer's move onto a button, its press and its release
    in one poll: ImGui spreads them over the next frames, and the button is pressed (here the
    clouds section's "add a layer": the config gains a layer)."""
    cfg = Config()

    def step(n):
        nonlocal cfg
        for _ in range(n):
            cfg = ins.frame(cfg, 0.2, W, 720)[0]  # tall enough for the clouds section

    def centre(name):
        x0, y0, x1, y1 = ins.rects[name]
        return (x0 + x1) / 2, (y0 + y1) / 2

    step(QUIET_FRAMES + 2)
    ins.mouse_pos(*centre("clouds"))  # open the section, one event a frame
    step(1)
    ins.mouse_button(0, True)
    step(1)
    ins.mouse_button(0, False)
    step(QUIET_FRAMES + 2)
    assert "clouds.layers.add" in ins.rects and len(cfg.clouds.layers) == 2
    ins.mouse_pos(*centre("clouds.layers.add"))  # move, press and release before one frame
    ins.mouse_button(0, True)
    ins.mouse_button(0, False)
    step(QUIET_FRAMES + 2)
    assert len(cfg.clouds.layers) == 3
    ins.mouse_pos(5.0, 5.0)  # and a press and release off any button changes nothing
    ins.mouse_button(0, True)
    ins.mouse_button(0, False)
    step(QUIET_FRAMES + 2)
    assert len(cfg.clouds.layers) == 3


def test_a_weather_map_typed_into_the_panel_is_checked_then_taken(ins, tmp_path):
    """The clouds section's weather_map field: a path typed and entered is taken when the file
    is a weather map; a missing file is refused with its one-line message, the config unchanged."""
    from PIL import Image

    good = tmp_path / "map.png"
    Image.fromarray(np.full((8, 8), 200, np.uint8)).save(good)
    cfg = Config()
    tall = 2400  # the whole clouds section in view

    def step(n=QUIET_FRAMES + 2):
        nonlocal cfg
        for _ in range(n):
            cfg = ins.frame(cfg, 0.2, W, tall)[0]

    def click(name):
        x0, y0, x1, y1 = ins.rects[name]
        ins.mouse_pos((x0 + x1) / 2, (y0 + y1) / 2)
        step(1)
        ins.mouse_button(0, True)
        step(1)
        ins.mouse_button(0, False)
        step()

    def enter(text):
        click("clouds.weather_map")  # (empty: a refused path is not kept)
        for ch in text:
            ins.char(ord(ch))
            step(1)
        ins.key("enter", True)
        step(1)
        ins.key("enter", False)
        step()

    step()
    click("clouds")
    assert "clouds.weather_map" in ins.rects
    enter(str(tmp_path / "missing.png"))
    assert cfg.clouds.weather_map == ""
    assert "does not exist" in ins.error and "\n" not in ins.error
    enter(str(good))
    assert cfg.clouds.weather_map == str(good)
    assert ins.error == ""
