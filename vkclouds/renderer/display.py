"""The display pass: the last pass of a colour-managed frame (vkclouds/display.py). It reads the
frame's resolved scene-linear colour (a half-float target) and writes the OpenColorIO
display/view transform of it, through its baked 3D LUT, into an 8-bit UNORM image that is read
back (glsl/display.vert, glsl/display.frag)."""

from __future__ import annotations

import numpy as np

from vkclouds.gpu import GpuObject
from vkclouds.gpu.commands import draw, transition
from vkclouds.gpu.memory import Sampler, output_image, sampled_image
from vkclouds.gpu.targets import begin_pass, end_pass
from vkclouds.renderer.screen import screen_pass
from vkclouds.scene.contracts import LUT_BINDING, SOURCE_BINDING

DISPLAY_FORMAT = "VK_FORMAT_R8G8B8A8_UNORM"  # the LUT's output is display-encoded already
LUT_FORMAT = "VK_FORMAT_R16G16B16A16_SFLOAT"
STAGES = {"vert": "display.vert", "frag": "display.frag"}


class DisplayLut(GpuObject):
    """A display/view transform's LUT on the GPU: the 3D image and its trilinear sampler (kept
    across the display passes a window makes as it is resized)."""

    def __init__(self, ctx, lut: np.ndarray):
        super().__init__(ctx, "the display LUT")
        try:
            n = lut.shape[0]
            self.image = self.keep(sampled_image(ctx, (n, n, n), LUT_FORMAT, "the display LUT"))
            self.image.upload(lut)
            self.sampler = self.keep(Sampler(ctx, repeat=False, linear=True))
        except BaseException:
            self.close()
            raise


class DisplayPass(GpuObject):
    """Owns the display pass's render pass, framebuffers and pipeline (and, offscreen, its 8-bit
    output); ``record`` turns ``source`` (an OffscreenTarget made ``sampled``) into the output.
    ``lut``: a DisplayLut, or the LUT array (uploaded into a DisplayLut of this pass's own);
    ``outputs``: a window's swapchain image views of ``output_format``, ending in
    ``final_layout`` (PRESENT_SRC), instead of an image of our own."""

    def __init__(self, ctx, source, lut, *, outputs=None, output_format: str = DISPLAY_FORMAT, final_layout: int | None = None):
        super().__init__(ctx, "the display pass")
        self.source = source
        self.output = None
        w, h = source.width, source.height
        try:
            self.lut = lut if isinstance(lut, DisplayLut) else self.keep(DisplayLut(ctx, lut))
            self.texel_sampler = self.keep(Sampler(ctx, repeat=False, linear=False))
            if outputs is None:
                self.output = self.keep(output_image(ctx, w, h, output_format, "the display output"))
                outputs = [self.output.view]
            self.render_pass, self.framebuffers, self.pipeline = screen_pass(
                self, STAGES, output_format, outputs, w, h, final_layout=final_layout, label="the display pass"
            )
            self.set = self.pipeline.layout.allocate_set()
            self.set.write_image(SOURCE_BINDING.binding, source.color, self.texel_sampler, layout="VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
            self.set.write_image(LUT_BINDING.binding, self.lut.image, self.lut.sampler)
        except BaseException:
            self.close()
            raise

    # a frame's tail (vkclouds/renderer/clouds.py: Frame.with_tails)
    name, stage = "display", "tail"

    def key(self, frame) -> tuple:
        return (id(self), frame.image)

    def record(self, cmd, frame=None) -> None:
        """After the frame's render pass: its resolved colour -> the display transform -> output
        ``frame.image`` (a window's swapchain image; 0 offscreen, and without a frame)."""
        index = frame.image if frame is not None else 0
        self.alive()
        transition(cmd, self.source.color, "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
        begin_pass(cmd, self.render_pass, self.framebuffers[index], self.source.width, self.source.height, 1, (0.0, 0.0, 0.0, 1.0))
        self.pipeline.bind(cmd, self.set)
        draw(cmd, 3)
        end_pass(cmd)
        if self.output is not None:
            self.output.layout = "VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL"

    def readback(self) -> np.ndarray:
        """The display-encoded frame, uint8 [height, width, 4]."""
        return self.output.readback()
