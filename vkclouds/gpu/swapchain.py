"""Window surface and swapchain: format and present-mode choice, per-image framebuffers over a
render pass that ends in PRESENT_SRC, rebuilt on resize / out-of-date / suboptimal, and the
acquire/present calls whose positive codes (VkSuboptimalKhr, VkTimeout) the `vulkan` package
raises as exceptions."""

from __future__ import annotations

import logging

from vkclouds.errors import DeviceUnsuitable, VulkanError
from vkclouds.gpu._vk import call, ffi, track, untrack, vk
from vkclouds.gpu.memory import Image
from vkclouds.gpu.targets import DEPTH_FORMAT, begin_pass, make_framebuffer, make_render_pass

log = logging.getLogger("vkclouds.gpu")
PREFERRED_FORMATS = ("VK_FORMAT_B8G8R8A8_SRGB", "VK_FORMAT_R8G8B8A8_SRGB")


def create_surface(ctx, window) -> object:
    """A VkSurfaceKHR for a GLFW window, owned by the context (destroyed before the instance)."""
    import glfw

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


class Swapchain:
    def __init__(self, ctx, surface, width: int, height: int, *, vsync: bool = True, samples: int = 1):
        self.ctx, self.surface, self.samples, self.vsync = ctx, surface, samples, vsync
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
        by_name = {}
        for f in fmts:
            for name in PREFERRED_FORMATS:
                if f.format == getattr(vk, name) and f.colorSpace == vk.VK_COLOR_SPACE_SRGB_NONLINEAR_KHR:
                    by_name[name] = f
        if not by_name:
            raise DeviceUnsuitable(f"the window surface offers no sRGB 8-bit format on {ctx.device_name}")
        self.format_name = next(n for n in PREFERRED_FORMATS if n in by_name)
        self.format = getattr(vk, self.format_name)
        modes = list(self._modes(ctx.physical_device, surface))
        if vsync:
            self.present_mode = vk.VK_PRESENT_MODE_FIFO_KHR
        else:
            self.present_mode = next((m for m in (vk.VK_PRESENT_MODE_MAILBOX_KHR, vk.VK_PRESENT_MODE_IMMEDIATE_KHR) if m in modes),
                                     vk.VK_PRESENT_MODE_FIFO_KHR)
        self.present_mode_name = {vk.VK_PRESENT_MODE_FIFO_KHR: "FIFO", vk.VK_PRESENT_MODE_MAILBOX_KHR: "MAILBOX",
                                  vk.VK_PRESENT_MODE_IMMEDIATE_KHR: "IMMEDIATE"}.get(self.present_mode, str(self.present_mode))
        self.render_pass = make_render_pass(ctx, self.format_name, samples, vk.VK_IMAGE_LAYOUT_PRESENT_SRC_KHR)
        self.handle = None
        self.views, self.framebuffers, self.images = [], [], []
        self.depth = self.msaa = None
        self.index = 0
        ctx.adopt(self)
        try:
            self._build(width, height)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ (re)build
    def _build(self, width: int, height: int) -> None:
        ctx = self.ctx
        caps = self._caps(ctx.physical_device, self.surface)
        cur = caps.currentExtent
        if cur.width != 0xFFFFFFFF:
            width, height = cur.width, cur.height
        width = max(caps.minImageExtent.width, min(caps.maxImageExtent.width, width))
        height = max(caps.minImageExtent.height, min(caps.maxImageExtent.height, height))
        self.width, self.height = int(width), int(height)
        count = caps.minImageCount + 1
        if caps.maxImageCount:
            count = min(count, caps.maxImageCount)
        old = self.handle
        info = vk.VkSwapchainCreateInfoKHR(
            surface=self.surface, minImageCount=count, imageFormat=self.format, imageColorSpace=vk.VK_COLOR_SPACE_SRGB_NONLINEAR_KHR,
            imageExtent=vk.VkExtent2D(width=self.width, height=self.height), imageArrayLayers=1,
            imageUsage=vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT, imageSharingMode=vk.VK_SHARING_MODE_EXCLUSIVE,
            preTransform=caps.currentTransform, compositeAlpha=vk.VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR,
            presentMode=self.present_mode, clipped=vk.VK_TRUE, oldSwapchain=old,
        )
        self.handle = call(self._create, ctx.device, info, None, what=f"creating a {self.width}x{self.height} swapchain")
        track("VkSwapchainKHR")
        if old is not None:
            self._destroy(ctx.device, old, None)
            untrack("VkSwapchainKHR")
        self.images = list(self._images(ctx.device, self.handle))
        for img in self.images:
            vinfo = vk.VkImageViewCreateInfo(
                image=img, viewType=vk.VK_IMAGE_VIEW_TYPE_2D, format=self.format,
                subresourceRange=vk.VkImageSubresourceRange(aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, baseMipLevel=0, levelCount=1,
                                                            baseArrayLayer=0, layerCount=1),
            )
            self.views.append(call(vk.vkCreateImageView, ctx.device, vinfo, None, what="creating a swapchain image view"))
            track("VkImageView")
        self.depth = Image(ctx, (self.width, self.height, 1), DEPTH_FORMAT, vk.VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                           samples=self.samples, what="the window depth buffer", dim=2)
        if self.samples > 1:
            self.msaa = Image(ctx, (self.width, self.height, 1), self.format_name,
                              vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | vk.VK_IMAGE_USAGE_TRANSIENT_ATTACHMENT_BIT,
                              samples=self.samples, what="the window MSAA colour", dim=2)
        for view in self.views:
            attach = [self.msaa.view, self.depth.view, view] if self.samples > 1 else [view, self.depth.view]
            self.framebuffers.append(make_framebuffer(ctx, self.render_pass, attach, self.width, self.height))
        log.debug("swapchain %dx%d, %d images, %s, %s", self.width, self.height, len(self.images), self.format_name, self.present_mode_name)

    def _teardown(self, keep_swapchain: bool) -> None:
        dev = self.ctx.device
        for fb in self.framebuffers:
            vk.vkDestroyFramebuffer(dev, fb, None)
            untrack("VkFramebuffer")
        self.framebuffers = []
        for v in self.views:
            vk.vkDestroyImageView(dev, v, None)
            untrack("VkImageView")
        self.views = []
        for name in ("depth", "msaa"):
            img = getattr(self, name)
            if img is not None:
                img.close()
                setattr(self, name, None)
        if not keep_swapchain and self.handle is not None:
            self._destroy(dev, self.handle, None)
            untrack("VkSwapchainKHR")
            self.handle = None

    def rebuild(self, width: int, height: int) -> None:
        """New images at the window's size (after a resize, VK_ERROR_OUT_OF_DATE or SUBOPTIMAL)."""
        vk.vkDeviceWaitIdle(self.ctx.device)
        self._teardown(keep_swapchain=True)  # the old swapchain is retired by the new one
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
        info = ffi.new("VkPresentInfoKHR*", {"sType": vk.VK_STRUCTURE_TYPE_PRESENT_INFO_KHR, "waitSemaphoreCount": 1,
                                              "pWaitSemaphores": sems, "swapchainCount": 1, "pSwapchains": swaps, "pImageIndices": idx})
        res = self._present(self.ctx.queue, info)
        if res in (vk.VK_ERROR_OUT_OF_DATE_KHR, vk.VK_SUBOPTIMAL_KHR):
            return False
        if res != vk.VK_SUCCESS:
            raise VulkanError(f"vkQueuePresentKHR failed with VkResult {res}")
        return not self.suboptimal

    def begin(self, cmd, clear_rgba) -> None:
        begin_pass(cmd, self.render_pass, self.framebuffers[self.index], self.width, self.height, self.samples, clear_rgba)

    def end(self, cmd) -> None:
        vk.vkCmdEndRenderPass(cmd.handle)

    def close(self) -> None:
        if self.render_pass is None and self.handle is None:
            return
        self._teardown(keep_swapchain=False)
        if self.render_pass is not None:
            vk.vkDestroyRenderPass(self.ctx.device, self.render_pass, None)
            untrack("VkRenderPass")
            self.render_pass = None
        self.ctx.release(self)


def _raw_device_fn(device, name: str):
    ptr = vk.lib.vkGetDeviceProcAddr(device, name.encode())
    if ptr == ffi.NULL:
        raise VulkanError(f"{name} is not available (VK_KHR_swapchain not enabled?)")
    return ffi.cast(f"PFN_{name}", ptr)


class Semaphore:
    def __init__(self, ctx):
        self.ctx = ctx
        self.handle = call(vk.vkCreateSemaphore, ctx.device, vk.VkSemaphoreCreateInfo(), None, what="creating a semaphore")
        track("VkSemaphore")
        ctx.adopt(self)

    def close(self) -> None:
        if self.handle is not None:
            vk.vkDestroySemaphore(self.ctx.device, self.handle, None)
            untrack("VkSemaphore")
            self.handle = None
            self.ctx.release(self)


def submit_frame(cmd, wait_semaphore, signal_semaphore) -> None:
    """Submit ``cmd`` waiting for the acquired image and signalling the present semaphore; the
    command buffer's fence tells when its resources (frame slot) are free again."""
    cmd.fence.reset()
    cmds = ffi.new("VkCommandBuffer[]", [cmd.handle])
    waits = [wait_semaphore.handle]
    stages = ffi.new("VkPipelineStageFlags[]", [vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT])
    signals = [signal_semaphore.handle]
    info = vk.VkSubmitInfo(waitSemaphoreCount=1, pWaitSemaphores=waits, pWaitDstStageMask=stages, commandBufferCount=1,
                           pCommandBuffers=cmds, signalSemaphoreCount=1, pSignalSemaphores=signals)
    call(vk.vkQueueSubmit, cmd.ctx.queue, 1, [info], cmd.fence.handle, what="submitting a window frame")
    cmd.submitted = True
