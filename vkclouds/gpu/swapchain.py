"""Window surface and swapchain: format and present-mode choice, per-image framebuffers over a
render pass that ends in PRESENT_SRC, rebuilt on resize / out-of-date / suboptimal, and the
acquire/present calls whose positive codes (VkSuboptimalKhr, VkTimeout) the `vulkan` package
raises as exceptions."""

from __future__ import annotations

import logging

from vkclouds.errors import DeviceUnsuitable, VulkanError
from vkclouds.extras import need
from vkclouds.gpu._vk import GpuObject, call, ffi, vk
from vkclouds.gpu.memory import Image
from vkclouds.gpu.targets import _SERIALS, DEPTH_FORMAT, HDR_FORMAT, OffscreenTarget, begin_pass, make_framebuffer, make_render_pass

log = logging.getLogger("vkclouds.gpu")
PREFERRED_FORMATS = ("VK_FORMAT_B8G8R8A8_SRGB", "VK_FORMAT_R8G8B8A8_SRGB")
# a linear swapchain (an OpenColorIO view): the display pass writes display-encoded values as they are
UNORM_FORMATS = ("VK_FORMAT_B8G8R8A8_UNORM", "VK_FORMAT_R8G8B8A8_UNORM")
PRESENT_SRC = 1000001002  # VK_IMAGE_LAYOUT_PRESENT_SRC_KHR: where a pass into a swapchain image leaves it


def create_surface(ctx, window) -> object:
    """A VkSurfaceKHR for a GLFW window, owned by the context (destroyed before the instance)."""
    glfw = need("glfw", "the viewer")
    ptr = ffi.new("VkSurfaceKHR*")
    res = glfw.create_window_surface(ctx.instance, window, None, ptr)
    if res != 0:
        raise VulkanError(f"glfwCreateWindowSurface failed with VkResult {res} while creating the window surface")
    surface = ptr[0]
    destroy = vk.vkGetInstanceProcAddr(ctx.instance, "vkDestroySurfaceKHR")
    inst = ctx.instance
    # the surface must die after the swapchain but before the instance: our own LIFO list does that
    ctx._own_handle("VkSurfaceKHR", lambda: destroy(inst, surface, None))
    return surface


class _Images(GpuObject):
    """One generation of a swapchain: the VkSwapchainKHR, its image views, framebuffers and the
    depth / MSAA images of that size. A rebuild makes the next generation (retiring this one's
    swapchain through oldSwapchain) and then closes this one."""

    def __init__(self, sc, width: int, height: int, old=None):
        super().__init__(sc.ctx, f"the {width}x{height} swapchain")
        self.width, self.height = width, height
        self.serial = next(_SERIALS)  # (SurfaceBuffer's framebuffers over its images are cached by it)
        ctx, dev = sc.ctx, sc.ctx.device
        count = sc.image_count
        info = vk.VkSwapchainCreateInfoKHR(
            surface=sc.surface,
            minImageCount=count,
            imageFormat=sc.format,
            imageColorSpace=vk.VK_COLOR_SPACE_SRGB_NONLINEAR_KHR,
            imageExtent=vk.VkExtent2D(width=width, height=height),
            imageArrayLayers=1,
            imageUsage=vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT,
            imageSharingMode=vk.VK_SHARING_MODE_EXCLUSIVE,
            preTransform=sc.transform,
            compositeAlpha=vk.VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR,
            presentMode=sc.present_mode,
            clipped=vk.VK_TRUE,
            oldSwapchain=old,
        )
        destroy = sc._destroy
        try:
            self.handle = self.own(
                "VkSwapchainKHR", call(sc._create, dev, info, None, what=f"creating a {width}x{height} swapchain"), lambda h: destroy(dev, h, None)
            )
            self.images = list(sc._images(dev, self.handle))
            self.views, self.framebuffers, self.linear = [], [], None
            for img in self.images:
                vinfo = vk.VkImageViewCreateInfo(
                    image=img,
                    viewType=vk.VK_IMAGE_VIEW_TYPE_2D,
                    format=sc.format,
                    subresourceRange=vk.VkImageSubresourceRange(
                        aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, baseMipLevel=0, levelCount=1, baseArrayLayer=0, layerCount=1
                    ),
                )
                view = self.own(
                    "VkImageView",
                    call(vk.vkCreateImageView, dev, vinfo, None, what="creating a swapchain image view"),
                    lambda v: vk.vkDestroyImageView(dev, v, None),
                )
                self.views.append(view)
            if sc.linear:
                # the frame is drawn into a half-float target; the display pass (vkclouds/renderer/
                # display.py) writes its transform into the swapchain images, over framebuffers of its own
                self.linear = self.keep(OffscreenTarget(ctx, width, height, samples=sc.samples, color_format=HDR_FORMAT, sampled=True))
                return
            self.depth = self.keep(
                Image(
                    ctx,
                    (width, height, 1),
                    DEPTH_FORMAT,
                    vk.VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                    samples=sc.samples,
                    what="the window depth buffer",
                    dim=2,
                )
            )
            self.msaa = None
            if sc.samples > 1:
                self.msaa = self.keep(
                    Image(
                        ctx,
                        (width, height, 1),
                        sc.format_name,
                        vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT,  # (not transient: the deferred path's passes store and load it)
                        samples=sc.samples,
                        what="the window MSAA colour",
                        dim=2,
                    )
                )
            for view in self.views:
                attach = [self.msaa.view, self.depth.view, view] if sc.samples > 1 else [view, self.depth.view]
                self.framebuffers.append(make_framebuffer(self, sc.render_pass, attach, width, height))
        except BaseException:
            self.close()
            raise


class Swapchain(GpuObject):
    """The window's swapchain. ``linear``: an 8-bit UNORM swapchain whose frames are drawn into a
    half-float target of each generation's size (``gen.linear``; begin/end draw there) and
    written into the images by a display pass (an OpenColorIO view)."""

    def __init__(self, ctx, surface, width: int, height: int, *, vsync: bool = True, samples: int = 1, linear: bool = False):
        super().__init__(ctx, "the window swapchain")
        self.surface, self.samples, self.vsync, self.linear = surface, samples, vsync, linear
        gi = lambda n: vk.vkGetInstanceProcAddr(ctx.instance, n)  # noqa: E731
        gd = lambda n: vk.vkGetDeviceProcAddr(ctx.device, n)  # noqa: E731
        self._support = gi("vkGetPhysicalDeviceSurfaceSupportKHR")
        self._caps = gi("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")
        self._formats = gi("vkGetPhysicalDeviceSurfaceFormatsKHR")
        self._modes = gi("vkGetPhysicalDeviceSurfacePresentModesKHR")
        self._create = gd("vkCreateSwapchainKHR")
        self._destroy = gd("vkDestroySwapchainKHR")
        self._images = gd("vkGetSwapchainImagesKHR")
        # acquire and present are called raw: the bindings raise on VK_SUBOPTIMAL_KHR and drop the
        # acquired index, but a suboptimal image is still acquired (its semaphore will signal)
        self._acquire = _raw_device_fn(ctx.device, "vkAcquireNextImageKHR")
        self._present = _raw_device_fn(ctx.device, "vkQueuePresentKHR")
        self.suboptimal = False
        if not self._support(ctx.physical_device, ctx.queue_family, surface):
            raise DeviceUnsuitable(f"{ctx.device_name} cannot present to this window from queue family {ctx.queue_family}")
        fmts = self._formats(ctx.physical_device, surface)
        wanted = UNORM_FORMATS if linear else PREFERRED_FORMATS
        by_name = {}
        for f in fmts:
            for name in wanted:
                if f.format == getattr(vk, name) and f.colorSpace == vk.VK_COLOR_SPACE_SRGB_NONLINEAR_KHR:
                    by_name[name] = f
        if not by_name:
            raise DeviceUnsuitable(f"the window surface offers no {'UNORM' if linear else 'sRGB'} 8-bit format on {ctx.device_name}")
        self.format_name = next(n for n in wanted if n in by_name)
        self.format = getattr(vk, self.format_name)
        modes = list(self._modes(ctx.physical_device, surface))
        if vsync:
            self.present_mode = vk.VK_PRESENT_MODE_FIFO_KHR
        else:
            self.present_mode = next(
                (m for m in (vk.VK_PRESENT_MODE_MAILBOX_KHR, vk.VK_PRESENT_MODE_IMMEDIATE_KHR) if m in modes), vk.VK_PRESENT_MODE_FIFO_KHR
            )
        self.present_mode_name = {
            vk.VK_PRESENT_MODE_FIFO_KHR: "FIFO",
            vk.VK_PRESENT_MODE_MAILBOX_KHR: "MAILBOX",
            vk.VK_PRESENT_MODE_IMMEDIATE_KHR: "IMMEDIATE",
        }.get(self.present_mode, str(self.present_mode))
        if linear:  # the renderer's pipelines are built for the half-float target's pass
            self.color_format = HDR_FORMAT
            self.render_pass = make_render_pass(self, HDR_FORMAT, samples, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
            self.render_pass_load = None  # (the half-float target's own)
        else:
            self.color_format = self.format_name
            self.render_pass = make_render_pass(self, self.format_name, samples, vk.VK_IMAGE_LAYOUT_PRESENT_SRC_KHR)
            self.render_pass_load = make_render_pass(self, self.format_name, samples, vk.VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, load=True)
        self.gen = None
        self.index = 0
        try:
            self._build(width, height)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ (re)build
    @property
    def handle(self):
        return self.gen.handle

    @property
    def width(self) -> int:
        return self.gen.width

    @property
    def height(self) -> int:
        return self.gen.height

    def _build(self, width: int, height: int) -> None:
        ctx = self.ctx
        caps = self._caps(ctx.physical_device, self.surface)
        cur = caps.currentExtent
        if cur.width != 0xFFFFFFFF:
            width, height = cur.width, cur.height
        width = int(max(caps.minImageExtent.width, min(caps.maxImageExtent.width, width)))
        height = int(max(caps.minImageExtent.height, min(caps.maxImageExtent.height, height)))
        count = caps.minImageCount + 1
        self.image_count = min(count, caps.maxImageCount) if caps.maxImageCount else count
        self.transform = caps.currentTransform
        old = self.gen
        self.gen = self.keep(_Images(self, width, height, old.handle if old is not None else None))
        self.builds = getattr(self, "builds", 0) + 1  # commands recorded for older framebuffers are stale
        if old is not None:
            old.close()  # its swapchain was retired by the new one
        log.debug("swapchain %dx%d, %d images, %s, %s", width, height, len(self.gen.images), self.format_name, self.present_mode_name)

    def rebuild(self, width: int, height: int) -> None:
        """New images at the window's size (after a resize, VK_ERROR_OUT_OF_DATE or SUBOPTIMAL)."""
        self.alive()
        vk.vkDeviceWaitIdle(self.ctx.device)
        self._build(width, height)

    # ------------------------------------------------------------------ per frame
    def acquire(self, semaphore) -> bool:
        """Acquire the next image into ``self.index``; False if the swapchain must be rebuilt first.
        A suboptimal image is used (and ``self.suboptimal`` set, so the caller rebuilds after it)."""
        idx = ffi.new("uint32_t*")
        res = self._acquire(self.ctx.device, self.handle, 10**9, semaphore.handle, ffi.NULL, idx)
        if res == vk.VK_ERROR_OUT_OF_DATE_KHR:
            return False
        if res == vk.VK_TIMEOUT:
            raise VulkanError("vkAcquireNextImageKHR timed out after 1 s (the window system stopped presenting)")
        if res not in (vk.VK_SUCCESS, vk.VK_SUBOPTIMAL_KHR):
            raise VulkanError(f"vkAcquireNextImageKHR failed with VkResult {res}")
        self.suboptimal = res == vk.VK_SUBOPTIMAL_KHR
        self.index = int(idx[0])
        return True

    def present(self, semaphore) -> bool:
        """Queue the current image for presentation; False if the swapchain should be rebuilt."""
        sems = ffi.new("VkSemaphore[]", [semaphore.handle])
        swaps = ffi.new("VkSwapchainKHR[]", [self.handle])
        idx = ffi.new("uint32_t[]", [self.index])
        info = ffi.new(
            "VkPresentInfoKHR*",
            {
                "sType": vk.VK_STRUCTURE_TYPE_PRESENT_INFO_KHR,
                "waitSemaphoreCount": 1,
                "pWaitSemaphores": sems,
                "swapchainCount": 1,
                "pSwapchains": swaps,
                "pImageIndices": idx,
            },
        )
        res = self._present(self.ctx.queue, info)
        if res in (vk.VK_ERROR_OUT_OF_DATE_KHR, vk.VK_SUBOPTIMAL_KHR):
            return False
        if res != vk.VK_SUCCESS:
            raise VulkanError(f"vkQueuePresentKHR failed with VkResult {res}")
        return not self.suboptimal

    def begin(self, cmd, clear_rgba, load: bool = False) -> None:
        """``load``: the colour the deferred path's geometry pass drew is loaded (OffscreenTarget.begin)."""
        self.alive()
        if self.linear:
            self.gen.linear.begin(cmd, clear_rgba, load)
            return
        rp = self.render_pass_load if load else self.render_pass
        begin_pass(cmd, rp, self.gen.framebuffers[self.index], self.width, self.height, self.samples, clear_rgba)

    def drawn_views(self) -> tuple:
        """The current image's colour view drawn into and the depth view (OffscreenTarget.drawn_views)."""
        if self.linear:
            return self.gen.linear.drawn_views()
        g = self.gen
        colour = g.msaa.view if g.msaa is not None else g.views[self.index]
        return (g.serial, self.index if g.msaa is None else 0), colour, g.depth.view

    def end(self, cmd) -> None:
        if self.linear:
            self.gen.linear.end(cmd)
            return
        vk.vkCmdEndRenderPass(cmd.handle)


def _raw_device_fn(device, name: str):
    ptr = vk.lib.vkGetDeviceProcAddr(device, name.encode())
    if ptr == ffi.NULL:
        raise VulkanError(f"{name} is not available (VK_KHR_swapchain not enabled?)")
    return ffi.cast(f"PFN_{name}", ptr)


class Semaphore(GpuObject):
    def __init__(self, ctx):
        super().__init__(ctx, "a semaphore")
        dev = ctx.device
        self.handle = self.own(
            "VkSemaphore",
            call(vk.vkCreateSemaphore, dev, vk.VkSemaphoreCreateInfo(), None, what="creating a semaphore"),
            lambda h: vk.vkDestroySemaphore(dev, h, None),
        )
