"""Command buffers and their one submission helper (``CommandBuffer.submit``: captures, the
viewer, benchmarks and the noise dispatch all submit through it), fences, image layout
barriers, timestamp and pipeline-statistics queries."""

from __future__ import annotations

import contextlib
import functools

from vkclouds.errors import DeviceUnsuitable, VulkanError
from vkclouds.gpu._vk import GpuObject, call, ffi, vk, vk_error_name

FENCE_TIMEOUT_NS = 120 * 10**9  # lavapipe is slow, but two minutes means something is stuck


class Fence(GpuObject):
    """A fence owned by its creator; ``wait()`` turns VkTimeout into a clear error."""

    def __init__(self, ctx, signaled: bool = False):
        super().__init__(ctx, "a fence")
        info = vk.VkFenceCreateInfo(flags=vk.VK_FENCE_CREATE_SIGNALED_BIT if signaled else 0)
        dev = ctx.device
        self.handle = self.own("VkFence", call(vk.vkCreateFence, dev, info, None, what="creating a fence"), lambda h: vk.vkDestroyFence(dev, h, None))

    def wait(self, what: str, timeout_ns: int = FENCE_TIMEOUT_NS) -> None:
        self.alive()
        try:
            vk.vkWaitForFences(self.ctx.device, 1, [self.handle], vk.VK_TRUE, timeout_ns)
        except vk.VkTimeout as exc:  # expected positive code: report it, don't hang
            raise VulkanError(f"timed out after {timeout_ns / 1e9:.0f} s waiting for {what}") from exc
        except (vk.VkError, vk.VkException) as exc:  # device lost etc.: report it, do not wait again
            raise VulkanError(f"vkWaitForFences failed with {vk_error_name(exc)} while waiting for {what}") from exc

    def reset(self) -> None:
        self.alive()
        vk.vkResetFences(self.ctx.device, 1, [self.handle])


# What every submission runs inside: nothing by default. A client that turns signals into
# exceptions (the CLI: SIGINT, SIGTERM, SIGHUP) installs a guard that holds them until the
# submission has been made (vkclouds/jobs.py: signals_held), so a signal never leaves a
# command buffer half submitted; the policy is the client's, not this layer's.
_submit_guard = contextlib.nullcontext


@functools.cache
def _begin_info(one_time: bool):
    """vkBeginCommandBuffer's info, made once for each kind (made on first use: without a
    loader, importing this module must not touch the bindings)."""
    info = ffi.new("VkCommandBufferBeginInfo *")
    info.sType = vk.VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO
    info.flags = vk.VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT if one_time else 0
    return info


def guard_submissions(factory) -> None:
    """Run every later submission inside ``factory()`` (a context manager); None: no guard."""
    global _submit_guard
    _submit_guard = factory or contextlib.nullcontext


class CommandBuffer(GpuObject):
    """A primary command buffer from the context's pool, with a fence for its submissions."""

    def __init__(self, ctx, label: str = "a command buffer"):
        super().__init__(ctx, label)
        info = vk.VkCommandBufferAllocateInfo(commandPool=ctx.command_pool, level=vk.VK_COMMAND_BUFFER_LEVEL_PRIMARY, commandBufferCount=1)
        dev, pool = ctx.device, ctx.command_pool
        # (set before anything that can fail or be interrupted: close() reads them)
        self._keepalive: list = []  # cffi objects (push-constant data...) that must outlive recording
        self.submitted = False  # set by every submit, cleared after the fence wait
        self._plain = None  # (command buffer array, VkSubmitInfo[1]) of a submission without semaphores
        # what the recorded commands depend on, set by a caller that resubmits them unchanged
        # while it holds (vkclouds/renderer/clouds.py's record_key); every begin() clears it
        self.recorded = None
        try:
            self.handle = self.own(
                "VkCommandBuffer",
                call(vk.vkAllocateCommandBuffers, dev, info, what="allocating a command buffer")[0],
                lambda h: vk.vkFreeCommandBuffers(dev, pool, 1, [h]),
            )
            self.fence = self.keep(Fence(ctx))
        except BaseException:
            self.close()
            raise

    def keep_alive(self, obj):
        """Keep ``obj`` alive until the next ``begin()`` (cffi memory used by recorded commands)."""
        self._keepalive.append(obj)
        return obj

    def begin(self, one_time: bool = True) -> None:
        self.alive()
        vk.vkResetCommandBuffer(self.handle, 0)
        self._keepalive.clear()
        self.recorded = None
        call(vk.vkBeginCommandBuffer, self.handle, _begin_info(bool(one_time)), what="beginning a command buffer")

    def end(self) -> None:
        self.alive()
        call(vk.vkEndCommandBuffer, self.handle, what="ending a command buffer")

    def submit(self, what: str = "a GPU submission", wait=None, signal=None, wait_stage: int | None = None, after=()) -> None:
        """The one submission helper: submit with this buffer's fence, optionally waiting on and
        signalling a semaphore (the viewer's acquire and present); ``wait_done()`` waits for it.
        ``after``: command buffers run after this one in the same submission (the viewer's
        panel), done when this one's fence says so."""
        self.alive()
        self.fence.reset()
        if wait is None and signal is None and not after:
            # a frame's plain submission: the same VkSubmitInfo every time
            if self._plain is None:
                cmds = ffi.new("VkCommandBuffer[]", [self.handle])
                self._plain = (cmds, ffi.new("VkSubmitInfo[1]", [vk.VkSubmitInfo(commandBufferCount=1, pCommandBuffers=cmds)]))
            with _submit_guard():
                call(vk.vkQueueSubmit, self.ctx.queue, 1, self._plain[1], self.fence.handle, what=f"submitting {what}")
                self.submitted = True
            return
        # built with cffi directly: the bindings' struct constructors cost tens of microseconds
        # each, and the viewer makes this one every frame
        cmds = ffi.new("VkCommandBuffer[]", [self.handle, *(c.handle for c in after)])
        info = ffi.new("VkSubmitInfo[1]")
        info[0].sType = vk.VK_STRUCTURE_TYPE_SUBMIT_INFO
        info[0].commandBufferCount = 1 + len(after)
        info[0].pCommandBuffers = cmds
        keep = [cmds]
        if wait is not None:
            waits = ffi.new("VkSemaphore[1]", [wait.handle])
            stages = ffi.new("VkPipelineStageFlags[1]", [wait_stage or vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT])
            info[0].waitSemaphoreCount = 1
            info[0].pWaitSemaphores = waits
            info[0].pWaitDstStageMask = stages
            keep += [waits, stages]
        if signal is not None:
            signals = ffi.new("VkSemaphore[1]", [signal.handle])
            info[0].signalSemaphoreCount = 1
            info[0].pSignalSemaphores = signals
            keep.append(signals)
        # SIGINT/SIGTERM wait until the flag says the buffer is pending: their handler raises
        # right after a C call returns, and a close() that found the flag unset would free a
        # buffer (and fence) still in use
        with _submit_guard():
            call(vk.vkQueueSubmit, self.ctx.queue, 1, info, self.fence.handle, what=f"submitting {what}")
            self.submitted = True
            for c in after:
                c.submitted = False  # (its completion is this buffer's fence)
        del keep

    def wait_done(self, what: str = "a GPU submission") -> None:
        """Wait for the last submit (if it is still pending)."""
        if self.submitted:
            self.fence.wait(what)
            self.submitted = False

    def submit_and_wait(self, what: str = "a GPU submission") -> None:
        self.submit(what)
        self.wait_done(what)

    def _before_close(self) -> None:
        if self.submitted:
            # still pending (an exception, Ctrl-C or SIGTERM came between submit and wait):
            # freeing it now would be a use-after-free in the driver
            try:
                self.fence.wait("a command buffer being closed", timeout_ns=10 * 10**9)
            except VulkanError:
                self.ctx.wait_idle()
            self.submitted = False
        self._keepalive.clear()


@contextlib.contextmanager
def one_time_commands(ctx, what: str):
    """``with one_time_commands(ctx, 'uploading x') as cmd:`` records, submits and waits."""
    cb = CommandBuffer(ctx)
    try:
        cb.begin()
        yield cb
        cb.end()
        cb.submit_and_wait(what)
    finally:
        cb.close()


_ACCESS_FOR_LAYOUT = {
    "VK_IMAGE_LAYOUT_UNDEFINED": (0, "VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT"),
    "VK_IMAGE_LAYOUT_GENERAL": (
        "VK_ACCESS_SHADER_READ_BIT|VK_ACCESS_SHADER_WRITE_BIT",
        "VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT",
    ),
    "VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL": ("VK_ACCESS_TRANSFER_READ_BIT", "VK_PIPELINE_STAGE_TRANSFER_BIT"),
    "VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL": ("VK_ACCESS_TRANSFER_WRITE_BIT", "VK_PIPELINE_STAGE_TRANSFER_BIT"),
    "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL": (
        "VK_ACCESS_SHADER_READ_BIT",
        "VK_PIPELINE_STAGE_VERTEX_SHADER_BIT|VK_PIPELINE_STAGE_TESSELLATION_EVALUATION_SHADER_BIT"
        "|VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT|VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT",
    ),
    "VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL": (
        "VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT",
        "VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT",
    ),
}


def _bits(spec) -> int:
    if not spec:
        return 0
    out = 0
    for name in spec.split("|"):
        out |= getattr(vk, name)
    return out


def transition(cmd: CommandBuffer, image, new_layout: str, aspect: int | None = None) -> None:
    """Record a full-image layout transition from the image's tracked layout to ``new_layout``."""
    old = image.layout
    src_access, src_stage = _ACCESS_FOR_LAYOUT[old]
    dst_access, dst_stage = _ACCESS_FOR_LAYOUT[new_layout]
    barrier = vk.VkImageMemoryBarrier(
        srcAccessMask=_bits(src_access),
        dstAccessMask=_bits(dst_access),
        oldLayout=getattr(vk, old),
        newLayout=getattr(vk, new_layout),
        srcQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED,
        dstQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED,
        image=image.handle,
        subresourceRange=image.subresource_range(aspect),
    )
    vk.vkCmdPipelineBarrier(cmd.handle, _bits(src_stage), _bits(dst_stage), 0, 0, None, 0, None, 1, [barrier])
    image.layout = new_layout


class TimestampQueries(GpuObject):
    """A small timestamp query pool: ``write(cmd, i)`` then ``seconds(a, b)`` after the submit."""

    def __init__(self, ctx, count: int = 2):
        self.ctx = ctx
        self.count = count
        self.period_ns = ctx.limits.timestampPeriod
        fam = vk.vkGetPhysicalDeviceQueueFamilyProperties(ctx.physical_device)[ctx.queue_family]
        self.valid_bits = fam.timestampValidBits
        if self.valid_bits == 0 or not ctx.limits.timestampComputeAndGraphics:
            raise DeviceUnsuitable(f"{ctx.device_name} has no timestamp queries on its queue")
        info = vk.VkQueryPoolCreateInfo(queryType=vk.VK_QUERY_TYPE_TIMESTAMP, queryCount=count)
        super().__init__(ctx, "a timestamp query pool")
        dev = ctx.device
        self.handle = self.own(
            "VkQueryPool",
            call(vk.vkCreateQueryPool, dev, info, None, what="creating a timestamp query pool"),
            lambda h: vk.vkDestroyQueryPool(dev, h, None),
        )

    def reset(self, cmd: CommandBuffer) -> None:
        vk.vkCmdResetQueryPool(cmd.handle, self.handle, 0, self.count)

    def write(self, cmd: CommandBuffer, index: int, stage: str = "bottom") -> None:
        """``stage='top'`` stamps before the following work starts, ``'bottom'`` after it is done."""
        bit = vk.VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT if stage == "top" else vk.VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT
        vk.vkCmdWriteTimestamp(cmd.handle, bit, self.handle, index)

    def ticks(self, count: int | None = None) -> list[int]:
        """The first ``count`` (default: all) stamps, waiting for them."""
        count = self.count if count is None else count
        data = ffi.new("uint64_t[]", count)
        call(
            vk.vkGetQueryPoolResults,
            self.ctx.device,
            self.handle,
            0,
            count,
            count * 8,
            data,
            8,
            vk.VK_QUERY_RESULT_64_BIT | vk.VK_QUERY_RESULT_WAIT_BIT,
            what="reading timestamp queries",
        )
        mask = (1 << self.valid_bits) - 1 if self.valid_bits < 64 else (1 << 64) - 1
        return [int(data[i]) & mask for i in range(count)]

    def seconds(self, a: int = 0, b: int = 1) -> float:
        t = self.ticks()
        return (t[b] - t[a]) * self.period_ns * 1e-9

    def intervals_ms(self, count: int) -> list[float]:
        """The milliseconds between consecutive stamps of the first ``count``."""
        t = self.ticks(count)
        return [(b - a) * self.period_ns * 1e-6 for a, b in zip(t, t[1:], strict=False)]


# The commands recorded every frame (the viewer's panel) call the loader's entry points directly,
# with cffi values: the bindings' wrappers and struct constructors cost tens of microseconds a call
# on a slow host. The loader copies what these point to when the command is recorded.


def bind_vertex_buffer(cmd: CommandBuffer, buffer, binding: int = 0) -> None:
    vk.lib.vkCmdBindVertexBuffers(cmd.handle, binding, 1, ffi.new("VkBuffer[1]", [buffer.handle]), ffi.new("VkDeviceSize[1]", [0]))


def draw(cmd: CommandBuffer, vertex_count: int, first_vertex: int = 0) -> None:
    vk.lib.vkCmdDraw(cmd.handle, vertex_count, 1, first_vertex, 0)


def draw_indexed(cmd: CommandBuffer, index_count: int, first_index: int = 0, vertex_offset: int = 0) -> None:
    vk.lib.vkCmdDrawIndexed(cmd.handle, index_count, 1, first_index, vertex_offset, 0)


def set_scissor(cmd: CommandBuffer, x: int, y: int, width: int, height: int) -> None:
    vk.lib.vkCmdSetScissor(cmd.handle, 0, 1, ffi.new("VkRect2D *", ((int(x), int(y)), (int(width), int(height)))))


class PipelineStatistics(GpuObject):
    """Tessellation-evaluation invocations, control patches and clipping invocations (the
    primitives reaching the clipper) of what is recorded between ``begin`` and ``end``."""

    def __init__(self, ctx):
        if "pipelineStatisticsQuery" not in ctx.features:
            raise DeviceUnsuitable(f"{ctx.device_name} has no pipeline statistics queries")
        self.ctx = ctx
        # result order follows the bit order
        self.flags = (
            vk.VK_QUERY_PIPELINE_STATISTIC_CLIPPING_INVOCATIONS_BIT
            | vk.VK_QUERY_PIPELINE_STATISTIC_FRAGMENT_SHADER_INVOCATIONS_BIT
            | vk.VK_QUERY_PIPELINE_STATISTIC_TESSELLATION_CONTROL_SHADER_PATCHES_BIT
            | vk.VK_QUERY_PIPELINE_STATISTIC_TESSELLATION_EVALUATION_SHADER_INVOCATIONS_BIT
        )
        info = vk.VkQueryPoolCreateInfo(queryType=vk.VK_QUERY_TYPE_PIPELINE_STATISTICS, queryCount=1, pipelineStatistics=self.flags)
        super().__init__(ctx, "a pipeline-statistics query pool")
        dev = ctx.device
        self.handle = self.own(
            "VkQueryPool",
            call(vk.vkCreateQueryPool, dev, info, None, what="creating a pipeline-statistics query pool"),
            lambda h: vk.vkDestroyQueryPool(dev, h, None),
        )

    def reset(self, cmd: CommandBuffer) -> None:
        vk.vkCmdResetQueryPool(cmd.handle, self.handle, 0, 1)

    def begin(self, cmd: CommandBuffer) -> None:
        vk.vkCmdBeginQuery(cmd.handle, self.handle, 0, 0)

    def end(self, cmd: CommandBuffer) -> None:
        vk.vkCmdEndQuery(cmd.handle, self.handle, 0)

    def results(self) -> dict[str, int]:
        data = ffi.new("uint64_t[]", 4)
        call(
            vk.vkGetQueryPoolResults,
            self.ctx.device,
            self.handle,
            0,
            1,
            32,
            data,
            32,
            vk.VK_QUERY_RESULT_64_BIT | vk.VK_QUERY_RESULT_WAIT_BIT,
            what="reading pipeline statistics",
        )
        # Vulkan returns the enabled statistics in order of increasing bit value
        by_bit = sorted(
            [
                (vk.VK_QUERY_PIPELINE_STATISTIC_CLIPPING_INVOCATIONS_BIT, "clipping_invocations"),
                (vk.VK_QUERY_PIPELINE_STATISTIC_FRAGMENT_SHADER_INVOCATIONS_BIT, "fragment_invocations"),
                (vk.VK_QUERY_PIPELINE_STATISTIC_TESSELLATION_CONTROL_SHADER_PATCHES_BIT, "tess_control_patches"),
                (vk.VK_QUERY_PIPELINE_STATISTIC_TESSELLATION_EVALUATION_SHADER_INVOCATIONS_BIT, "tess_eval_invocations"),
            ]
        )
        return {name: int(data[i]) for i, (_, name) in enumerate(by_bit)}


def bind_index_buffer(cmd: CommandBuffer, buffer, bits: int = 32) -> None:
    vk.lib.vkCmdBindIndexBuffer(cmd.handle, buffer.handle, 0, vk.VK_INDEX_TYPE_UINT32 if bits == 32 else vk.VK_INDEX_TYPE_UINT16)


INDIRECT_STRIDE = 20  # sizeof(VkDrawIndexedIndirectCommand), five uint32; glsl/cull.comp writes them (Command, vkclouds/scene/contracts.py)


def draw_indexed_indirect(cmd: CommandBuffer, buffer, offset: int, draw_count: int) -> None:
    """``draw_count`` commands from ``buffer`` at ``offset`` (more than one: multiDrawIndirect)."""
    vk.vkCmdDrawIndexedIndirect(cmd.handle, buffer.handle, offset, draw_count, INDIRECT_STRIDE)


def draw_indexed_indirect_count(cmd: CommandBuffer, buffer, offset: int, count_buffer, count_offset: int, max_draws: int) -> None:
    """As many commands as the uint at ``count_offset`` says, at most ``max_draws`` (Vulkan 1.2's
    drawIndirectCount)."""
    vk.vkCmdDrawIndexedIndirectCount(cmd.handle, buffer.handle, offset, count_buffer.handle, count_offset, max_draws, INDIRECT_STRIDE)


# Every stage a draw pass reads the frame's compute output in: indirect commands, indices and
# vertices, and images sampled by the vertex, tessellation and fragment shaders (the sea's noise
# slices displace it in the vertex and tessellation-evaluation stages).
# (DRAW_INDIRECT | VERTEX_INPUT | VERTEX_SHADER | TESSELLATION_CONTROL_SHADER |
# TESSELLATION_EVALUATION_SHADER | FRAGMENT_SHADER; a number, so that importing this module never
# needs the loader; tests/unit/test_contracts.py checks it against the bindings)
DRAW_READ_STAGES = 0x2 | 0x4 | 0x8 | 0x10 | 0x20 | 0x80


def _memory_barrier(cmd: CommandBuffer, src_stages: int, dst_stages: int, src_access: int, dst_access: int) -> None:
    barrier = vk.VkMemoryBarrier(srcAccessMask=src_access, dstAccessMask=dst_access)
    vk.vkCmdPipelineBarrier(cmd.handle, src_stages, dst_stages, 0, 1, [barrier], 0, None, 0, None)


def draw_to_compute_barrier(cmd: CommandBuffer) -> None:
    """Before a frame's compute passes rewrite their outputs: the draws of the frame submitted
    before (same buffers and images, same queue) have finished reading them (write after read:
    an execution dependency is enough)."""
    _memory_barrier(cmd, DRAW_READ_STAGES, vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 0)


def compute_to_draw_barrier(cmd: CommandBuffer) -> None:
    """What the frame's compute passes wrote becomes the draws' indirect commands, indices and
    vertices, and what their vertex, tessellation and fragment shaders sample (an image kept in
    the GENERAL layout)."""
    _memory_barrier(
        cmd,
        vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
        DRAW_READ_STAGES,
        vk.VK_ACCESS_SHADER_WRITE_BIT,
        vk.VK_ACCESS_INDIRECT_COMMAND_READ_BIT | vk.VK_ACCESS_INDEX_READ_BIT | vk.VK_ACCESS_VERTEX_ATTRIBUTE_READ_BIT | vk.VK_ACCESS_SHADER_READ_BIT,
    )


def compute_to_compute_barrier(cmd: CommandBuffer) -> None:
    """What one compute dispatch wrote, a later one of the same command buffer reads."""
    _memory_barrier(
        cmd,
        vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
        vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
        vk.VK_ACCESS_SHADER_WRITE_BIT,
        vk.VK_ACCESS_SHADER_READ_BIT,
    )


def copy_buffer(cmd: CommandBuffer, src, dst, nbytes: int) -> None:
    vk.vkCmdCopyBuffer(cmd.handle, src.handle, dst.handle, 1, [vk.VkBufferCopy(srcOffset=0, dstOffset=0, size=nbytes)])


class RecordedCommands(GpuObject):
    """Command buffers recorded once and resubmitted: one per ``place`` (a frame slot, or a slot
    and a swapchain image), recorded again only when the key of what it would record changes."""

    def __init__(self, ctx, label: str = "recorded frame commands"):
        super().__init__(ctx, label)
        self.buffers: dict = {}
        self.recordings = 0  # how many times any of them was recorded (tests, benchmarks)

    def get(self, place, key, record) -> CommandBuffer:
        """The buffer for ``place``, done with its last submission, holding what ``record(cmd)``
        records for ``key`` (recorded now if it holds something else)."""
        cb = self.buffers.get(place)
        if cb is None:
            cb = self.buffers[place] = self.keep(CommandBuffer(self.ctx, f"{self.label} {place}"))
        cb.wait_done("a frame's earlier submission")
        if cb.recorded != key:
            cb.begin(one_time=False)
            record(cb)
            cb.end()
            cb.recorded = key
            self.recordings += 1
        return cb

    def wait_all(self) -> None:
        for cb in self.buffers.values():
            cb.wait_done("a frame")
