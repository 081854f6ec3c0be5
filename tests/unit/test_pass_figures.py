"""The figures a device that times only whole render passes shows (vkclouds/renderer/clouds.py:
pass_figures): each render pass's draws as one, named for what it does."""

from vkclouds.renderer.clouds import DEFERRED_STEPS, FRAME_STEPS, pass_figures


def test_the_forward_frame_is_one_render_pass_figure():
    names = [s.name for s in FRAME_STEPS]
    figures = pass_figures(names)
    assert {figures[n] for n in ("objects", "sea", "sky", "background", "finish")} == {"render pass"}
    assert figures["cull"] == "cull" and figures["slices"] == "slices"


def test_the_deferred_frame_is_a_geometry_figure_and_a_light_figure():
    names = [s.name for s in DEFERRED_STEPS]
    figures = pass_figures(names)
    assert {figures[n] for n in ("objects", "sea", "sky", "geometry")} == {"geometry pass"}
    assert {figures[n] for n in ("light", "background", "finish")} == {"light pass"}
    # a render pass of one draw is that draw's figure, its end included; tails are their own
    assert pass_figures(["cull", "light", "finish", "a tail"]) == {"cull": "cull", "light": "light", "finish": "light", "a tail": "a tail"}
