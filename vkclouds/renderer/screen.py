"""Passes that draw over whole images of one format (the display transform, the AOV views and
the viewer's panel): a render pass, a framebuffer per image and one pipeline of their stages,
with the bindings reflected from the SPIR-V and one descriptor set."""

from __future__ import annotations

from vkclouds.gpu.pipelines import GraphicsPipeline, GraphicsState, reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.gpu.targets import color_render_pass, make_framebuffer

FLAT = dict(depth_test=False, depth_write=False, depth_stencil=False)  # no depth attachment


def screen_pass(
    owner, stages: dict, fmt: str, views: list, width: int, height: int, *, label: str, final_layout=None, load_from=None, state=None, **pipeline
):
    """``owner``'s render pass over ``views`` (ending in ``final_layout``; loading them from
    ``load_from``, else cleared), their framebuffers and the pipeline of ``stages`` (stage ->
    SPIR-V name; ``state`` a GraphicsState, by default no depth and no blend; ``pipeline``:
    GraphicsPipeline's ``spec``, ``push_size``), all owned by ``owner``."""
    render_pass = color_render_pass(owner, [fmt], final_layout=final_layout, load_from=load_from)
    framebuffers = [make_framebuffer(owner, render_pass, [v], width, height) for v in views]
    code = {name: load_spirv(src) for name, src in stages.items()}
    bindings = reflected_bindings({stages[k]: v for k, v in code.items()})
    pipe = owner.keep(GraphicsPipeline(owner.ctx, code, render_pass, state or GraphicsState(**FLAT), bindings, max_sets=1, label=label, **pipeline))
    return render_pass, framebuffers, pipe
