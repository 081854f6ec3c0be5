"""The viewer's AOV views: a render pass (depth, normal or mask: glsl/include/aov.glsl) drawn into
a float target by a CloudRenderer of that AOV, then shown in the window as a picture
(glsl/aov_view.frag) by a full-screen pass over the swapchain image."""

from __future__ import annotations

from vkclouds.gpu import GpuObject
from vkclouds.gpu.commands import draw, transition
from vkclouds.gpu.memory import Sampler
from vkclouds.gpu.targets import OffscreenTarget, begin_pass, end_pass
from vkclouds.renderer.clouds import CloudRenderer
from vkclouds.renderer.screen import screen_pass
from vkclouds.scene.contracts import AOV, AOVS, SOURCE_BINDING, SRGB_TARGET

STAGES = {"vert": "display.vert", "frag": "aov_view.frag"}
VALUES_FORMAT = "VK_FORMAT_R32G32B32A32_SFLOAT"


class AovView(GpuObject):
    """For one window size: the float target, a CloudRenderer of the AOV ``name``, and the pass
    that shows its values in the swapchain's ``views`` (``fmt``), ending in ``layout``."""

    def __init__(self, ctx, volume, cfg, name: str, fmt: str, views: list, width: int, height: int, layout: int, wireframe: bool = False):
        super().__init__(ctx, f"the {name} view")
        self.aov, self.width, self.height = name, width, height
        try:
            self.target = self.keep(OffscreenTarget(ctx, width, height, samples=1, color_format=VALUES_FORMAT, sampled=True))
            self.renderer = self.keep(
                CloudRenderer(
                    ctx,
                    volume,
                    self.target.render_pass,
                    1,
                    radius=cfg.clouds.radius,
                    ring_cell=cfg.clouds.ring_cell,
                    slots=2,
                    objects=cfg.objects,
                    layers=len(cfg.clouds.layers),
                    aov=AOVS[name],
                    wireframe=wireframe,
                )
            )
            self.sampler = self.keep(Sampler(ctx, repeat=False, linear=False))
            self.render_pass, self.framebuffers, self.pipeline = screen_pass(
                self,
                STAGES,
                fmt,
                views,
                width,
                height,
                final_layout=layout,
                spec={SRGB_TARGET.id: "SRGB" in fmt, AOV.id: AOVS[name]},
                label=f"the {name} view",
            )
            self.set = self.pipeline.layout.allocate_set()
            self.set.write_image(SOURCE_BINDING.binding, self.target.color, self.sampler, layout="VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
        except BaseException:
            self.close()
            raise

    # a frame's tail (vkclouds/renderer/clouds.py: Frame.with_tails), after its own renderer's steps
    name, stage = "aov view", "tail"

    def key(self, frame) -> tuple:
        return (id(self), frame.image)

    def record(self, cmd, frame) -> None:
        """After the AOV renderer's frame into the target: its values as a picture into swapchain
        image ``frame.image``."""
        image = frame.image
        transition(cmd, self.target.color, "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL")
        begin_pass(cmd, self.render_pass, self.framebuffers[image], self.width, self.height, 1, (0.0, 0.0, 0.0, 1.0))
        self.pipeline.bind(cmd, self.set)
        draw(cmd, 3)
        end_pass(cmd)
