"""The GPU layer on lavapipe: device choice, object ownership, limits, upload/readback, pipelines."""

from __future__ import annotations

import re

import numpy as np
import pytest
from support import ROOT, lavapipe_only

from vkclouds.errors import DeviceLimitError, DeviceUnsuitable, VulkanError
from vkclouds.gpu import Context, Image, live_objects
from vkclouds.gpu.memory import HOST, Buffer


def test_live_objects_return_to_zero_after_close():
    before = live_objects()
    with Context(validation=True) as c:
        img = Image(c, (17, 9, 1), "VK_FORMAT_R8G8B8A8_UNORM", _usage_transfer(), what="t", dim=2)
        Buffer(c, 1024, 0x2, HOST, "b")  # TRANSFER_DST
        during = live_objects()
        assert during.get("VkImage", 0) == before.get("VkImage", 0) + 1
        assert during.get("VkBuffer", 0) == before.get("VkBuffer", 0) + 1
        assert during.get("VkDevice", 0) == before.get("VkDevice", 0) + 1
        img.close()
        img.close()  # idempotent
        assert live_objects().get("VkImage", 0) == before.get("VkImage", 0)
    assert live_objects() == before


def _usage_transfer():
    from vkclouds.gpu._vk import vk

    return vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT | vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT | vk.VK_IMAGE_USAGE_SAMPLED_BIT


def test_lavapipe_is_the_default_device(ctx):
    lavapipe_only(ctx)
    assert "llvmpipe" in ctx.device_name and ctx.is_cpu


def test_gpu_substring_picks_and_refuses(ctx):
    word = ctx.device_name.split()[0]
    with Context(validation=True, gpu=word.upper()) as c:  # case-insensitive substring
        assert c.device_name == ctx.device_name
    with pytest.raises(DeviceUnsuitable, match=f"no Vulkan device matches --gpu 'nonesuch'.*{re.escape(word)}"):
        Context(validation=True, gpu="nonesuch")
    assert live_objects() == {} or "VkInstance" not in live_objects() or live_objects()["VkInstance"] >= 1


@pytest.mark.parametrize(
    "fmt,dtype,comps",
    [
        ("VK_FORMAT_R8_UNORM", np.uint8, 1),
        ("VK_FORMAT_R8G8B8A8_UNORM", np.uint8, 4),
        ("VK_FORMAT_R16G16B16A16_SFLOAT", np.float16, 4),
        ("VK_FORMAT_R32_SFLOAT", np.float32, 1),
    ],
)
def test_upload_readback_roundtrip_with_row_padding(ctx, fmt, dtype, comps):
    rng = np.random.default_rng(1)
    # odd widths, so that rows need padding to the copy pitch
    for extent, dim in (((13, 7, 1), 2), ((5, 3, 6), 3)):
        w, h, d = extent
        shape = (d, h, w, comps)
        data = rng.integers(0, 255, shape).astype(dtype) if dtype == np.uint8 else rng.random(shape).astype(dtype)
        img = Image(ctx, extent, fmt, _usage_transfer(), what="roundtrip", dim=dim)
        try:
            assert img._row_pitch() >= w * img.texel_size and img._row_pitch() % img.texel_size == 0
            img.upload(data)
            back = img.readback()
        finally:
            img.close()
        expect = data if dim == 3 else data[0]
        assert back.dtype == dtype and back.shape == expect.shape
        np.testing.assert_array_equal(back, expect)


def test_buffer_write_read(ctx):
    buf = Buffer(ctx, 4096, 0x1 | 0x2, HOST, "scratch")
    try:
        x = np.arange(1024, dtype=np.float32)
        buf.write(x)
        np.testing.assert_array_equal(buf.read(np.float32), x)
        with pytest.raises(DeviceLimitError, match="overflows"):
            buf.write(np.zeros(2048, np.float32))
    finally:
        buf.close()


def _compile_test_shaders(tmp_path):
    """The test's own shaders, compiled here: with the library toolchain where its extra is
    installed (a GPU machine may have no glslang-tools), else glslangValidator."""
    from vkclouds.shadercheck.check import resolve_toolchain
    from vkclouds.shadercheck.tools import compile_glsl, tool

    chain = resolve_toolchain("auto")
    if chain == "system":
        try:
            tool("glslangValidator")
        except Exception as exc:
            pytest.skip(f"no compiler for the test's shaders: {exc}")
    out = {}
    for stage in ("vert", "tesc", "tese", "frag"):
        src = ROOT / "tests" / "shaders" / f"quad.{stage}"
        spv = tmp_path / f"quad.{stage}.spv"
        assert not [d for d in compile_glsl(src, spv, toolchain=chain) if d.severity == "error"]
        out[stage] = spv.read_bytes()
    return out


@pytest.mark.parametrize("samples", [1, 4])
def test_tessellation_pipeline_renders_a_patch(ctx, tmp_path, samples):
    """The graphics builder with tesc/tese stages draws one quad patch into an offscreen target."""
    import struct

    from vkclouds.gpu import CommandBuffer, GraphicsPipeline, GraphicsState
    from vkclouds.gpu._vk import vk
    from vkclouds.gpu.memory import Buffer as Buf
    from vkclouds.gpu.targets import OffscreenTarget

    stages = _compile_test_shaders(tmp_path)
    target = OffscreenTarget(ctx, 64, 48, samples=samples)
    state = GraphicsState(
        patch_control_points=4,
        samples=samples,
        depth_test=False,
        depth_write=False,
        vertex_bindings=((0, 8),),
        vertex_attributes=((0, 0, "VK_FORMAT_R32G32_SFLOAT", 0),),
    )
    pipe = GraphicsPipeline(ctx, stages, target.render_pass, state, push_size=4, push_stages=("tesc",), label="the test quad")
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], np.float32)
    vbuf = Buf(ctx, corners.nbytes, vk.VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, HOST, "test vertices")
    vbuf.write(corners)
    cmd = CommandBuffer(ctx)
    try:
        cmd.begin()
        target.begin(cmd, (0.0, 0.0, 0.0, 1.0))
        pipe.bind(cmd)
        pipe.layout.push(cmd, struct.pack("<f", 8.0))
        vk.vkCmdBindVertexBuffers(cmd.handle, 0, 1, [vbuf.handle], [0])
        vk.vkCmdDraw(cmd.handle, 4, 1, 0, 0)
        target.end(cmd)
        cmd.end()
        cmd.submit_and_wait("the test quad")
        img = target.readback()
    finally:
        for o in (cmd, vbuf, pipe, target):
            o.close()
    assert img.shape == (48, 64, 4)
    # The quad covers the middle half; outside it stays the clear colour.
    assert tuple(img[2, 2, :3]) == (0, 0, 0)
    assert tuple(img[-3, -3, :3]) == (0, 0, 0)
    centre = img[24, 32]
    assert centre[2] == 255 and 100 < centre[0] < 220 and 100 < centre[1] < 220  # uv ~ 0.5, sRGB-encoded
    # u grows left to right across the patch
    assert img[24, 20, 0] < img[24, 44, 0]


def test_use_after_close_names_the_object(ctx):
    from vkclouds.gpu import CommandBuffer
    from vkclouds.gpu.memory import uniform_buffer
    from vkclouds.gpu.targets import OffscreenTarget

    buf = uniform_buffer(ctx, 64, "the test uniforms")
    buf.close()
    with pytest.raises(VulkanError, match="the test uniforms was used after close"):
        buf.write(np.zeros(16, np.float32))
    target = OffscreenTarget(ctx, 8, 8)
    target.close()
    with pytest.raises(VulkanError, match="the 8x8 offscreen target was used after close"):
        target.readback()
    cmd = CommandBuffer(ctx, "the test commands")
    cmd.close()
    cmd.close()  # idempotent
    with pytest.raises(VulkanError, match="the test commands was used after close"):
        cmd.begin()


def test_every_object_has_one_owner_and_bytes_are_counted(ctx):
    from vkclouds.gpu import GpuObject, live_bytes
    from vkclouds.gpu.memory import storage_buffer

    before_objects, before_bytes = live_objects(), live_bytes().get("VkDeviceMemory", 0)
    parent = GpuObject(ctx, "a test parent")
    child = storage_buffer(ctx, 1 << 20, "a test child")
    assert child in ctx._children and live_bytes()["VkDeviceMemory"] >= before_bytes + (1 << 20)
    parent.keep(child)
    assert child not in ctx._children and child in parent._kept  # moved, not shared
    parent.close()
    assert child.closed and live_objects() == before_objects and live_bytes().get("VkDeviceMemory", 0) == before_bytes


def test_closing_a_context_cannot_loop_forever():
    """A child whose close() never releases itself (a bug) still lets the context close."""
    from vkclouds.gpu import Context

    c = Context(validation=True)

    class Stubborn:
        calls = 0

        def close(self):
            Stubborn.calls += 1  # and never c.release(self)

    c.adopt(Stubborn())
    c.close()
    assert Stubborn.calls == 1 and c._children == []


def test_frame_ring_slots_and_recording(ctx):
    """gpu/frames.py: slots come round in turn, a slot waits for what it submitted last, and a
    place's commands are recorded once while their key holds."""
    from vkclouds.gpu.commands import compute_to_draw_barrier
    from vkclouds.gpu.frames import FrameRing

    ring = FrameRing(ctx, 2, "test frames")
    try:
        seen = []
        for _ in range(6):
            slot, waited = ring.next_slot()
            seen.append((slot, waited))
            cmd = ring.record(("frame", slot), "same key", compute_to_draw_barrier)
            assert ring.submit(slot, cmd, "a test frame") is None  # offscreen: no render-done semaphore
        ring.wait_all()
        assert seen == [(0, False), (1, False), (0, True), (1, True), (0, True), (1, True)]
        assert ring.recordings == 2 and ring.count == 6 and ring.acquired == []
    finally:
        ring.close()


def test_sync_validation_reports_an_unsynchronised_write(ctx):
    """Strict validation includes the layer's synchronization checks: two copies into one buffer
    with no barrier between them are a WRITE_AFTER_WRITE hazard, and the layer says so. Without
    VkValidationFeaturesEXT at instance creation the layer is silent about it."""
    from vkclouds.gpu._vk import vk
    from vkclouds.gpu.commands import copy_buffer, one_time_commands

    assert vk.VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME in ctx.instance_extensions
    usage = vk.VK_BUFFER_USAGE_TRANSFER_SRC_BIT | vk.VK_BUFFER_USAGE_TRANSFER_DST_BIT
    src, dst = Buffer(ctx, 256, usage, HOST, "src"), Buffer(ctx, 256, usage, HOST, "dst")
    try:
        before = len(ctx.validation_messages)
        with one_time_commands(ctx, "two unsynchronised copies") as cmd:
            copy_buffer(cmd, src, dst, 256)
            copy_buffer(cmd, src, dst, 256)
        got = ctx.validation_messages[before:]
        del ctx.validation_messages[before:]  # expected: the strict fixture must not fail on them
    finally:
        src.close()
        dst.close()
    assert any("SYNC-HAZARD-WRITE-AFTER-WRITE" in msg for _, msg in got), got
