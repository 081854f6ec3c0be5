"""Offscreen render target: colour (+ MSAA resolve) + depth, render pass, framebuffer, readback."""

from __future__ import annotations

import itertools

from vkclouds.gpu._vk import GpuObject, call, ffi, vk
from vkclouds.gpu.memory import Image

COLOR_FORMAT = "VK_FORMAT_R8G8B8A8_SRGB"
HDR_FORMAT = "VK_FORMAT_R16G16B16A16_SFLOAT"  # linear light, unclipped (the sun disc at thousands)
DEPTH_FORMAT = "VK_FORMAT_D32_SFLOAT"
SURFACE_FORMAT = "VK_FORMAT_R32G32B32A32_UINT"  # the deferred path's surface buffer, two of them (glsl/include/surface.glsl)
_SERIALS = itertools.count(1)  # a target's number: what a framebuffer over its images is cached by (SurfaceBuffer)


class OffscreenTarget(GpuObject):
    """Renders into an sRGB colour image; with ``samples > 1`` the MSAA colour is resolved into it."""

    def __init__(self, ctx, width: int, height: int, *, samples: int = 1, color_format: str = COLOR_FORMAT, sampled: bool = False):
        """``sampled``: the resolved colour is also read by a later pass (the display pass) and
        can be uploaded to."""
        super().__init__(ctx, f"the {width}x{height} offscreen target")
        self.width, self.height, self.samples = int(width), int(height), int(samples)
        self.render_pass = self.render_pass_load = self.framebuffer = None
        self.msaa = None
        self.serial = next(_SERIALS)
        usage_out = vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT
        if sampled:
            usage_out |= vk.VK_IMAGE_USAGE_SAMPLED_BIT | vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT
        try:
            # The resolved/single-sample image is the one read back.
            self.color = self.keep(Image(ctx, (self.width, self.height, 1), color_format, usage_out, what="the colour target", dim=2))
            if self.samples > 1:
                self.msaa = self.keep(
                    Image(
                        ctx,
                        (self.width, self.height, 1),
                        color_format,
                        vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT,  # (not transient: the deferred path's passes store and load it)
                        samples=self.samples,
                        what="the MSAA colour target",
                        dim=2,
                    )
                )
            self.depth = self.keep(
                Image(
                    ctx,
                    (self.width, self.height, 1),
                    DEPTH_FORMAT,
                    vk.VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                    samples=self.samples,
                    what="the depth target",
                    dim=2,
                )
            )
            self.render_pass = make_render_pass(self, color_format, self.samples, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
            self.render_pass_load = make_render_pass(self, color_format, self.samples, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, load=True)
            self.color_format = color_format
            views = [self.msaa.view if self.samples > 1 else self.color.view, self.depth.view] + ([self.color.view] if self.samples > 1 else [])
            self.framebuffer = make_framebuffer(self, self.render_pass, views, self.width, self.height)
        except BaseException:
            self.close()
            raise

    def begin(self, cmd, clear_rgba=(0.0, 0.0, 0.0, 1.0), load: bool = False) -> None:
        """``load``: the colour an earlier pass of the frame drew is loaded instead of cleared
        (the deferred path's light pass, after its geometry pass: SurfaceBuffer)."""
        self.alive()
        begin_pass(cmd, self.render_pass_load if load else self.render_pass, self.framebuffer, self.width, self.height, self.samples, clear_rgba)

    def drawn_views(self) -> tuple:
        """(a key for framebuffers over them, the colour view drawn into, the depth view): what the
        deferred path's geometry pass draws into (SurfaceBuffer)."""
        return (self.serial, 0), (self.msaa or self.color).view, self.depth.view

    def end(self, cmd) -> None:
        vk.vkCmdEndRenderPass(cmd.handle)
        self.color.layout = "VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL"

    def readback(self):
        """The resolved colour as uint8 ``[height, width, 4]`` (sRGB-encoded, as a PNG stores it),
        or float16 linear light for an HDR_FORMAT target."""
        self.alive()
        return self.color.readback()


def begin_pass(cmd, render_pass, framebuffer, width: int, height: int, samples: int, clear_rgba) -> None:
    """Begin ``render_pass`` clearing colour and depth, with a full viewport and scissor (built
    with cffi directly: the bindings' struct constructors cost tens of microseconds each, and the
    viewer's panel begins a pass every frame)."""
    count = 3 if samples > 1 else 2
    clears = ffi.new("VkClearValue[]", count)
    colour = [float(c) for c in clear_rgba]
    clears[0].color.float32 = colour
    clears[1].depthStencil.depth = 1.0
    if count == 3:
        clears[2].color.float32 = colour
    _begin(cmd, render_pass, framebuffer, width, height, clears, count)


def _begin(cmd, render_pass, framebuffer, width: int, height: int, clears, count: int) -> None:
    info = ffi.new("VkRenderPassBeginInfo *")
    info.sType = vk.VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO
    info.renderPass = render_pass
    info.framebuffer = framebuffer
    info.renderArea.extent.width = width
    info.renderArea.extent.height = height
    info.clearValueCount = count
    info.pClearValues = clears
    vk.lib.vkCmdBeginRenderPass(cmd.handle, info, vk.VK_SUBPASS_CONTENTS_INLINE)
    vk.lib.vkCmdSetViewport(cmd.handle, 0, 1, ffi.new("VkViewport *", (0.0, 0.0, float(width), float(height), 0.0, 1.0)))
    vk.lib.vkCmdSetScissor(cmd.handle, 0, 1, ffi.addressof(info.renderArea))


def _written_to_transfer():
    """A render pass's colour writes made visible to a transfer after it (the readback)."""
    return vk.VkSubpassDependency(
        srcSubpass=0,
        dstSubpass=vk.VK_SUBPASS_EXTERNAL,
        srcStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
        dstStageMask=vk.VK_PIPELINE_STAGE_TRANSFER_BIT | vk.VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT,
        srcAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
        dstAccessMask=vk.VK_ACCESS_TRANSFER_READ_BIT,
    )


def end_pass(cmd) -> None:
    vk.lib.vkCmdEndRenderPass(cmd.handle)


def vk_layout(name: str) -> int:
    """A VkImageLayout by name (for passes of other layers that name the layout they end in)."""
    return getattr(vk, name)


def color_render_pass(
    owner: GpuObject, formats: list[str | None], inputs: list[str | None] = (), final_layout: int | None = None, load_from: int | None = None
):
    """A render pass of one subpass with a colour attachment of each of ``formats`` at its
    location and an input attachment of each of ``inputs`` at its input attachment index (None:
    VK_ATTACHMENT_UNUSED there), no depth, one sample: the shape of a fragment shader's outputs
    and subpass inputs (check-shaders builds a program's pipeline for it); owned by ``owner``.
    ``final_layout``: where the colour attachments end (default: COLOR_ATTACHMENT_OPTIMAL; a
    window's display pass ends in PRESENT_SRC). ``load_from``: the colour is loaded, from this
    layout (a pass drawn over a finished frame: the viewer's panel), instead of left undefined."""
    attachments: list = []

    def references(fmts, layout: int, load: int, store: int, initial: int, final: int | None = None) -> list:
        """An attachment of each format (one sample, no stencil) used in ``layout``, and the subpass's references to them."""
        refs = []
        for fmt in fmts:
            if fmt is None:
                refs.append(vk.VkAttachmentReference(attachment=vk.VK_ATTACHMENT_UNUSED, layout=vk.VK_IMAGE_LAYOUT_UNDEFINED))
                continue
            refs.append(vk.VkAttachmentReference(attachment=len(attachments), layout=layout))
            attachments.append(
                vk.VkAttachmentDescription(
                    format=getattr(vk, fmt),
                    samples=vk.VK_SAMPLE_COUNT_1_BIT,
                    loadOp=load,
                    storeOp=store,
                    stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                    stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
                    initialLayout=initial,
                    finalLayout=layout if final is None else final,
                )
            )
        return refs

    refs = references(
        formats,
        vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
        vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE if load_from is None else vk.VK_ATTACHMENT_LOAD_OP_LOAD,
        vk.VK_ATTACHMENT_STORE_OP_STORE,
        vk.VK_IMAGE_LAYOUT_UNDEFINED if load_from is None else load_from,
        final_layout,
    )
    in_refs = references(
        inputs,
        vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
        vk.VK_ATTACHMENT_LOAD_OP_LOAD,
        vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
        vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
    )
    subpass = vk.VkSubpassDescription(
        pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
        colorAttachmentCount=len(refs),
        pColorAttachments=refs or None,
        inputAttachmentCount=len(in_refs),
        pInputAttachments=in_refs or None,
    )
    # the colour writes wait for what came before at the colour output stage (a swapchain image's
    # acquire semaphore is waited on there), and a transfer after the pass sees them. A pass that
    # loads the colour (the panel over a finished frame) reads what the pass before it wrote
    # there: that write is made visible to the load and its layout transition. The dependency is
    # the same with or without the load, so every pass of these formats stays compatible.
    deps = [
        vk.VkSubpassDependency(
            srcSubpass=vk.VK_SUBPASS_EXTERNAL,
            dstSubpass=0,
            srcStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
            dstStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
            srcAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
            dstAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_READ_BIT | vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
        ),
        _written_to_transfer(),
    ]
    info = vk.VkRenderPassCreateInfo(
        attachmentCount=len(attachments),
        pAttachments=attachments or None,
        subpassCount=1,
        pSubpasses=[subpass],
        dependencyCount=len(deps),
        pDependencies=deps,
    )
    dev = owner.ctx.device
    return owner.own(
        "VkRenderPass", call(vk.vkCreateRenderPass, dev, info, None, what="creating a render pass"), lambda h: vk.vkDestroyRenderPass(dev, h, None)
    )


def make_render_pass(owner: GpuObject, color_format: str, samples: int, final_layout: int, load: bool = False):
    """Colour (+ MSAA resolve) + depth render pass; the colour ends in ``final_layout`` (for the
    readback copy, or for presentation). The subpass dependencies are the same for both, so an
    offscreen pass of the swapchain's format is compatible with the window's pipelines (the
    viewer's screenshots). ``load``: the colour and the depth are loaded (from the layouts the
    deferred path's geometry pass leaves them in: surface_render_pass; the background clouds
    after the light test against the depth); a compatible pass, so the same framebuffers and
    pipelines serve both."""
    fmt = getattr(vk, color_format)
    ms = samples > 1
    attachments = [
        vk.VkAttachmentDescription(
            format=fmt,
            samples=samples,
            loadOp=vk.VK_ATTACHMENT_LOAD_OP_LOAD if load else vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
            storeOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE if ms else vk.VK_ATTACHMENT_STORE_OP_STORE,
            stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
            stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
            initialLayout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL if load else vk.VK_IMAGE_LAYOUT_UNDEFINED,
            finalLayout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL if ms else final_layout,
        ),
        vk.VkAttachmentDescription(
            format=getattr(vk, DEPTH_FORMAT),
            samples=samples,
            loadOp=vk.VK_ATTACHMENT_LOAD_OP_LOAD if load else vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
            storeOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
            stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
            stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
            initialLayout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL if load else vk.VK_IMAGE_LAYOUT_UNDEFINED,
            finalLayout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        ),
    ]
    if ms:
        attachments.append(
            vk.VkAttachmentDescription(
                format=fmt,
                samples=1,
                loadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE,
                stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
                initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
                finalLayout=final_layout,
            )
        )
    color_ref = [vk.VkAttachmentReference(attachment=0, layout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL)]
    depth_ref = vk.VkAttachmentReference(attachment=1, layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
    resolve_ref = [vk.VkAttachmentReference(attachment=2, layout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL)] if ms else None
    subpass = vk.VkSubpassDescription(
        pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
        colorAttachmentCount=1,
        pColorAttachments=color_ref,
        pResolveAttachments=resolve_ref,
        pDepthStencilAttachment=depth_ref,
    )
    deps = [
        _written_to_transfer(),
        vk.VkSubpassDependency(
            srcSubpass=vk.VK_SUBPASS_EXTERNAL,
            dstSubpass=0,
            srcStageMask=vk.VK_PIPELINE_STAGE_TRANSFER_BIT
            | vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT
            | vk.VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT,
            dstStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | vk.VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT,
            srcAccessMask=vk.VK_ACCESS_TRANSFER_READ_BIT | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT | vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
            dstAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT
            | vk.VK_ACCESS_COLOR_ATTACHMENT_READ_BIT
            | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
        ),
    ]
    subpasses = [subpass]
    info = vk.VkRenderPassCreateInfo(
        attachmentCount=len(attachments),
        pAttachments=attachments,
        subpassCount=1,
        pSubpasses=subpasses,
        dependencyCount=len(deps),
        pDependencies=deps,
    )
    dev = owner.ctx.device
    rp = call(vk.vkCreateRenderPass, dev, info, None, what="creating a render pass")
    return owner.own("VkRenderPass", rp, lambda h: vk.vkDestroyRenderPass(dev, h, None))


def surface_render_pass(owner: GpuObject, color_format: str, samples: int):
    """The deferred path's geometry pass: the frame's colour (the objects', the sky's; cleared,
    stored for the light pass, which loads it: make_render_pass's ``load``), its depth, and the
    sea's surface buffer, two SURFACE_FORMAT attachments cleared to zero (no sea) and left for
    the light pass's fragment shader to read (glsl/include/surface.glsl)."""

    def attachment(fmt: str, final: int, store: bool = True):
        return vk.VkAttachmentDescription(
            format=getattr(vk, fmt),
            samples=samples,
            loadOp=vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
            storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE if store else vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
            stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
            stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
            initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
            finalLayout=final,
        )

    colour = vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL
    read = vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL
    attachments = [
        attachment(color_format, colour),
        attachment(DEPTH_FORMAT, vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL),  # (the background clouds after the light test against it)
        attachment(SURFACE_FORMAT, read),
        attachment(SURFACE_FORMAT, read),
    ]
    subpass = vk.VkSubpassDescription(
        pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
        colorAttachmentCount=3,
        pColorAttachments=[vk.VkAttachmentReference(attachment=i, layout=colour) for i in (0, 2, 3)],
        pDepthStencilAttachment=vk.VkAttachmentReference(attachment=1, layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL),
    )
    frag_tests = vk.VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT | vk.VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT
    depth_rw = vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT
    colour_rw = vk.VK_ACCESS_COLOR_ATTACHMENT_READ_BIT | vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT
    deps = [
        # what the last frame did with these images: its light pass read the surface buffer, its
        # passes wrote the colour and the depth, a readback copied the colour
        vk.VkSubpassDependency(
            srcSubpass=vk.VK_SUBPASS_EXTERNAL,
            dstSubpass=0,
            srcStageMask=vk.VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT
            | vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT
            | frag_tests
            | vk.VK_PIPELINE_STAGE_TRANSFER_BIT,
            dstStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | frag_tests,
            srcAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
            dstAccessMask=colour_rw | depth_rw,
        ),
        # ... and what the light pass after it does: read the surface buffer, load the colour, write the depth's load
        vk.VkSubpassDependency(
            srcSubpass=0,
            dstSubpass=vk.VK_SUBPASS_EXTERNAL,
            srcStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | frag_tests,
            dstStageMask=vk.VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT | vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | frag_tests,
            srcAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
            dstAccessMask=vk.VK_ACCESS_SHADER_READ_BIT | colour_rw | depth_rw,
        ),
    ]
    info = vk.VkRenderPassCreateInfo(
        attachmentCount=len(attachments),
        pAttachments=attachments,
        subpassCount=1,
        pSubpasses=[subpass],
        dependencyCount=len(deps),
        pDependencies=deps,
    )
    dev = owner.ctx.device
    rp = call(vk.vkCreateRenderPass, dev, info, None, what="creating the geometry pass")
    return owner.own("VkRenderPass", rp, lambda h: vk.vkDestroyRenderPass(dev, h, None))


class SurfaceBuffer(GpuObject):
    """The deferred path's surface buffer for one size and sample count: two SURFACE_FORMAT
    images, and the geometry pass's framebuffers over them and a target's colour and depth (one
    a drawn colour view: a window's every swapchain image), made on first use."""

    MAX_FRAMEBUFFERS = 8  # past these (targets gone, swapchains rebuilt), the GPU is waited for and they are dropped

    def __init__(self, ctx, render_pass, width: int, height: int, samples: int):
        super().__init__(ctx, f"the {width}x{height} surface buffer")
        self.render_pass, self.width, self.height, self.samples = render_pass, int(width), int(height), int(samples)
        self.framebuffers: dict = {}
        usage = vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | vk.VK_IMAGE_USAGE_SAMPLED_BIT
        try:
            self.images = [
                self.keep(
                    Image(ctx, (self.width, self.height, 1), SURFACE_FORMAT, usage, samples=self.samples, what=f"the surface buffer ({i})", dim=2)
                )
                for i in range(2)
            ]
        except BaseException:
            self.close()
            raise

    def fits(self, target) -> bool:
        return (target.width, target.height, target.samples) == (self.width, self.height, self.samples)

    def begin(self, cmd, target, clear_rgba) -> None:
        """Begin the geometry pass over ``target``'s colour and depth (its current image)."""
        self.alive()
        key, colour, depth = target.drawn_views()
        fb = self.framebuffers.get(key)
        if fb is None:
            if len(self.framebuffers) >= self.MAX_FRAMEBUFFERS:
                self.ctx.wait_idle()
                for old in self.framebuffers.values():
                    old.close()
                self.framebuffers = {}
            fb = self.framebuffers[key] = self.keep(GpuObject(self.ctx, "a geometry-pass framebuffer"))
            fb.handle = make_framebuffer(fb, self.render_pass, [colour, depth, self.images[0].view, self.images[1].view], self.width, self.height)
        clears = ffi.new("VkClearValue[]", 4)
        clears[0].color.float32 = [float(c) for c in clear_rgba]
        clears[1].depthStencil.depth = 1.0
        clears[2].color.uint32 = [0, 0, 0, 0]
        clears[3].color.uint32 = [0, 0, 0, 0]
        _begin(cmd, self.render_pass, fb.handle, self.width, self.height, clears, 4)


def make_framebuffer(owner: GpuObject, render_pass, views: list, width: int, height: int):
    finfo = vk.VkFramebufferCreateInfo(renderPass=render_pass, attachmentCount=len(views), pAttachments=views, width=width, height=height, layers=1)
    dev = owner.ctx.device
    fb = call(vk.vkCreateFramebuffer, dev, finfo, None, what=f"creating a {width}x{height} framebuffer")
    return owner.own("VkFramebuffer", fb, lambda h: vk.vkDestroyFramebuffer(dev, h, None))
