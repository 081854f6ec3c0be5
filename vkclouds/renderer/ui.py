"""The viewer's panel pass: Dear ImGui's draw data (vkclouds/inspector.py makes it) drawn by our
own pipeline (glsl/ui.vert, glsl/ui.frag) over a finished swapchain image, as the frame's last
pass. The scene's passes are untouched: this one loads the presented image, draws ImGui's
triangles with its scissor rectangles and font atlas, and hands the image back for presenting.
Its commands are recorded every frame into a buffer of their own per slot, submitted after the
scene's (whose recording is reused while nothing in the scene changes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vkclouds.gpu import CommandBuffer, GpuObject
from vkclouds.gpu.commands import bind_index_buffer, bind_vertex_buffer, draw_indexed, set_scissor
from vkclouds.gpu.memory import Sampler, draw_buffer, sampled_image
from vkclouds.gpu.pipelines import GraphicsState
from vkclouds.gpu.targets import begin_pass, end_pass
from vkclouds.renderer.screen import FLAT, screen_pass
from vkclouds.scene.contracts import SOURCE_BINDING, SRGB_TARGET, UI_PUSH

STAGES = {"vert": "ui.vert", "frag": "ui.frag"}
ATLAS_FORMAT = "VK_FORMAT_R8G8B8A8_UNORM"
VERTEX = dict(  # ImDrawVert: position, uv (floats), colour (4 bytes)
    vertex_bindings=((0, 20),),
    vertex_attributes=((0, 0, "VK_FORMAT_R32G32_SFLOAT", 0), (1, 0, "VK_FORMAT_R32G32_SFLOAT", 8), (2, 0, "VK_FORMAT_R8G8B8A8_UNORM", 16)),
)


@dataclass
class UiDraw:
    """One frame of the panel: ``vertices`` (bytes of ImDrawVert), ``indices`` (uint32), and
    ``commands`` as (x0, y0, x1, y1 clip rectangle in pixels, index count, first index, vertex
    offset), the display's ``size`` in pixels."""

    vertices: bytes
    indices: np.ndarray
    commands: list
    size: tuple[float, float]


class UiPass(GpuObject):
    """Owns the panel's render pass (loading ``views``, the swapchain's images, from and back to
    ``layout``), its framebuffers, pipeline, font atlas and per-slot buffers and commands."""

    def __init__(self, ctx, fmt: str, views: list, width: int, height: int, layout: int, slots: int = 2):
        super().__init__(ctx, "the viewer's panel")
        self.width, self.height = width, height
        self.atlas = None
        self.buffers: list = [None] * slots  # (vertex buffer, index buffer) a slot, grown as needed
        try:
            state = GraphicsState(blend=True, **FLAT, **VERTEX)
            self.render_pass, self.framebuffers, self.pipeline = screen_pass(
                self, STAGES, fmt, views, width, height, final_layout=layout, load_from=layout, state=state, push_size=UI_PUSH.dtype.itemsize,
                spec={SRGB_TARGET.id: "SRGB" in fmt}, label="the viewer's panel",
            )  # fmt: skip
            self.sampler = self.keep(Sampler(ctx, repeat=False, linear=False))
            self.set = self.pipeline.layout.allocate_set()
            self.commands = [self.keep(CommandBuffer(ctx)) for _ in range(slots)]
        except BaseException:
            self.close()
            raise

    def upload_atlas(self, pixels: np.ndarray) -> None:
        """ImGui's font atlas, RGBA8 [height, width, 4] (the GPU must be idle)."""
        h, w = pixels.shape[:2]
        if self.atlas is None or self.atlas.extent[:2] != (w, h):
            if self.atlas is not None:
                self.atlas.close()
            self.atlas = self.keep(sampled_image(self.ctx, (w, h, 1), ATLAS_FORMAT, "the panel's font atlas"))
        self.atlas.upload(np.ascontiguousarray(pixels.reshape(1, h, w, 4)))
        self.set.write_image(SOURCE_BINDING.binding, self.atlas, self.sampler)

    def _buffers(self, slot: int, vbytes: int, ibytes: int):
        have = self.buffers[slot]
        if have is None or have[0].size < vbytes or have[1].size < ibytes:
            if have is not None:
                for b in have:
                    b.close()
            grow = (max(vbytes, 1 << 16) * 2, max(ibytes, 1 << 15) * 2)
            have = (
                self.keep(draw_buffer(self.ctx, grow[0], "vertex", "the panel's vertices")),
                self.keep(draw_buffer(self.ctx, grow[1], "index", "the panel's indices")),
            )
            self.buffers[slot] = have
        return have

    # a frame's last step, in commands of its own (vkclouds/renderer/clouds.py: STAGES): named in
    # the frame's list for its timestamp, recorded by the viewer with the panel's draw lists
    name, stage = "ui", "own"

    def key(self, frame) -> tuple:
        return ()

    def record(self, slot: int, image: int, ui: UiDraw, timestamps=None, stamp: int = 0) -> CommandBuffer:
        """This frame's panel into swapchain image ``image``: slot ``slot``'s command buffer (the
        GPU is done with that slot's last frame); with ``timestamps``, stamp ``stamp`` when done."""
        cmd = self.commands[slot]
        cmd.begin()
        begin_pass(cmd, self.render_pass, self.framebuffers[image], self.width, self.height, 1, (0.0, 0.0, 0.0, 0.0))
        if ui.commands and self.atlas is not None:
            vbuf, ibuf = self._buffers(slot, len(ui.vertices), ui.indices.nbytes)
            vbuf.write(np.frombuffer(ui.vertices, np.uint8))
            ibuf.write(ui.indices)
            self.pipeline.bind(cmd, self.set)
            sx, sy = 2.0 / ui.size[0], 2.0 / ui.size[1]
            self.pipeline.layout.push(cmd, np.array(((sx, sy), (-1.0, -1.0)), UI_PUSH.dtype).tobytes())
            bind_vertex_buffer(cmd, vbuf)
            bind_index_buffer(cmd, ibuf)
            for x0, y0, x1, y1, count, first, offset in ui.commands:
                x0, y0 = max(int(x0), 0), max(int(y0), 0)
                x1, y1 = min(int(x1 + 0.999), self.width), min(int(y1 + 0.999), self.height)
                if x1 <= x0 or y1 <= y0:
                    continue
                set_scissor(cmd, x0, y0, x1 - x0, y1 - y0)
                draw_indexed(cmd, count, first, offset)
        end_pass(cmd)
        if timestamps is not None:
            timestamps.write(cmd, stamp)
        cmd.end()
        return cmd
