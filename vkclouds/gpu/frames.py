"""Frames in flight, for the viewer and for offscreen capture alike.

A ``FrameRing`` of N slots holds, per slot, the command buffer it submitted last (with its fence)
and the semaphore the swapchain signals when it hands the slot an image; per swapchain image, the
render-done semaphore that present waits on. That one is per image, not per slot: present waits on
a semaphore no other frame can signal while the swapchain holds the image (the spec's rule behind
VUID-vkQueueSubmit-pSignalSemaphores-00067). Command buffers are recorded once per place (a slot,
with a swapchain image: each draws into its own framebuffer) and resubmitted while their key
holds (commands.RecordedCommands).
"""

from __future__ import annotations

from vkclouds.gpu._vk import GpuObject
from vkclouds.gpu.commands import CommandBuffer, RecordedCommands
from vkclouds.gpu.swapchain import Semaphore


class FrameRing(GpuObject):
    def __init__(self, ctx, slots: int = 2, label: str = "frame commands", *, present: bool = False):
        """``present``: frames go to a swapchain (an acquire semaphore a slot, a render-done
        semaphore an image); without it, offscreen frames, each waited for by its caller."""
        super().__init__(ctx, label)
        self.slots = slots
        self.commands = self.keep(RecordedCommands(ctx, label))
        self.acquired = [self.keep(Semaphore(ctx)) for _ in range(slots)] if present else []
        self.rendered: dict[int, Semaphore] = {}  # made as images first come; a rebuild waits for the device, so they outlive it
        self.last: list[CommandBuffer | None] = [None] * slots
        self.count = 0  # frames submitted

    def next_slot(self) -> tuple[int, bool]:
        """The slot of the next frame, once the GPU is done with what it submitted last; and
        whether it had submitted anything (so what that frame wrote, queries say, can be read)."""
        slot = self.count % self.slots
        previous = self.last[slot]
        waited = previous is not None and previous.submitted
        if waited:
            previous.wait_done("a frame in flight")
        return slot, waited

    def record(self, place, key, record) -> CommandBuffer:
        """The command buffer of ``place`` holding what ``record(cmd)`` records for ``key``."""
        return self.commands.get(place, key, record)

    def submit(self, slot: int, cmd: CommandBuffer, what: str, image: int | None = None, after=()):
        """Submit ``cmd`` as slot ``slot``'s frame; into swapchain image ``image`` it waits for the
        slot's acquire semaphore and signals the image's render-done semaphore, which it returns
        (for present). Offscreen (no image), the caller waits with ``cmd.wait_done()``."""
        done = None
        if image is None:
            cmd.submit(what)
        else:
            if image not in self.rendered:
                self.rendered[image] = self.keep(Semaphore(self.ctx))
            done = self.rendered[image]
            cmd.submit(what, wait=self.acquired[slot], signal=done, after=after)
        self.last[slot] = cmd
        self.count += 1
        return done

    def finish(self) -> list[int]:
        """Wait for every frame in flight, oldest first; the slots they were in, in that order."""
        order = [(self.count + k) % self.slots for k in range(self.slots)]
        done = []
        for slot in order:
            cmd = self.last[slot]
            if cmd is not None and cmd.submitted:
                cmd.wait_done("a frame in flight")
                done.append(slot)
        return done

    def wait_all(self) -> None:
        self.commands.wait_all()

    @property
    def recordings(self) -> int:
        return self.commands.recordings
