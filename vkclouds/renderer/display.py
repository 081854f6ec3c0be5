"""The display pass: the last pass of a colour-managed frame (vkclouds/display.py). It reads the
frame's resolved scene-linear colour (a half-float target) and writes the OpenColorIO
display/view transform of it, through its baked 3D LUT, into an 8-bit UNORM image that is read
back (glsl/display.vert, glsl/display.frag)."""

from __future__ import annotations

import numpy as np

from vkclouds.gpu import GpuObject
from vkclouds.gpu._vk import vk
from vkclouds.gpu.commands import draw, transition
from vkclouds.gpu.memory import Image, Sampler
from vkclouds.gpu.pipelines import GraphicsPipeline, GraphicsState, reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.gpu.targets import begin_pass, color_render_pass, make_framebuffer

DISPLAY_FORMAT = "VK_FORMAT_R8G8B8A8_UNORM"  # the LUT's output is display-encoded already
LUT_FORMAT = "VK_FORMAT_R16G16B16A16_SFLOAT"
STAGES = {"vert": "display.vert", "frag": "display.frag"}


class DisplayPass(GpuObject):
    """Owns the LUT (a 3D image), its sampler, the 8-bit output, its render pass, framebuffer and
    pipeline; ``record`` turns ``source`` (an OffscreenTarget made ``sampled``) into ``output``."""

    def __init__(self, ctx, source, lut: np.ndarray):
        super().__init__(ctx, "the display pass")
        self.source = source
        w, h = source.width, source.height
        try:
            n = lut.shape[0]
            self.lut = self.keep(
                Image(ctx, (n, n, n), LUT_FORMAT, vk.VK_IMAGE_USAGE_SAMPLED_BIT | vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT, what="the display LUT", dim=3)
            )
            self.lut.upload(lut)
            self.lut_sampler = self.keep(Sampler(ctx, repeat=False, linear=True))
            self.texel_sampler = self.keep(Sampler(ctx, repeat=False, linear=False))
            self.output = self.keep(
                Image(
                    ctx,
                    (w, h, 1),
                    DISPLAY_FORMAT,
                    vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT,
                    what="the display output",
                    dim=2,
                )
            )
            self.render_pass = color_render_pass(self, [DISPLAY_FORMAT])
            self.framebuffer = make_framebuffer(self, self.render_pass, [self.output.view], w, h)
            code = {name: load_spirv(src) for name, src in STAGES.items()}
            state = GraphicsState(depth_test=False, depth_write=False, depth_stencil=False)
            self.pipeline = self.keep(
                GraphicsPipeline(
                    ctx,
                    code,
                    self.render_pass,
                    state,
                    reflected_bindings({STAGES[k]: v for k, v in code.items()}),
                    max_sets=1,
                    label="the display pass",
                )
            )
            self.set = self.pipeline.layout.allocate_set()
            self.set.write_image(0, source.color, self.texel_sampler, layout="VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
            self.set.write_image(1, self.lut, self.lut_sampler)
        except BaseException:
            self.close()
            raise

    def record(self, cmd) -> None:
        """After the frame's render pass: its resolved colour -> the display transform -> output."""
        self.alive()
        transition(cmd, self.source.color, "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
        begin_pass(cmd, self.render_pass, self.framebuffer, self.source.width, self.source.height, 1, (0.0, 0.0, 0.0, 1.0))
        self.pipeline.bind(cmd, self.set)
        draw(cmd, 3)
        vk.vkCmdEndRenderPass(cmd.handle)
        self.output.layout = "VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL"

    def readback(self) -> np.ndarray:
        """The display-encoded frame, uint8 [height, width, 4]."""
        return self.output.readback()
