"""Memory stays flat. RSS is measured, not Python's counters: the driver's allocations (and
cffi's) are native, and a driver leak (llvmpipe leaked a few hundred KB on every draw of a
shader with an unrollable loop, see glsl/include/frame.glsl) shows only there."""

from __future__ import annotations

import gc

import numpy as np
from support.memory import rss_mb


# In the manner of wgpu-py's tests_mem: make and close each kind of object many times; after
# each round the live-object counts are back where they were, and RSS does not creep.
def _factories(ctx):
    from vkclouds.gpu import Binding, CommandBuffer, ComputePipeline, GraphicsPipeline, GraphicsState, Sampler, TimestampQueries
    from vkclouds.gpu.commands import PipelineStatistics, one_time_commands
    from vkclouds.gpu.memory import index_buffer, storage_buffer, uniform_buffer, vertex_buffer, volume_image
    from vkclouds.gpu.pipelines import PipelineLayout, reflected_bindings
    from vkclouds.gpu.shaders import ShaderModule, load_spirv
    from vkclouds.gpu.swapchain import Semaphore
    from vkclouds.gpu.targets import OffscreenTarget
    from vkclouds.noise_params import NoiseParams
    from vkclouds.renderer.clouds import CLOUD_STAGES, CORNER_INPUT, load_stage_code
    from vkclouds.worley.volume import generate

    target = OffscreenTarget(ctx, 32, 32, samples=4)
    data = np.arange(4096, dtype=np.float32)

    def uniform():
        b = uniform_buffer(ctx, 592)
        b.write(np.zeros(148, np.float32))
        return b

    def readback_target():
        t = OffscreenTarget(ctx, 64, 48, samples=4)
        cmd = CommandBuffer(ctx)
        cmd.begin()
        t.begin(cmd, (0.2, 0.4, 0.6, 1.0))
        t.end(cmd)
        cmd.end()
        cmd.submit_and_wait("a clear")
        px = t.readback().reshape(-1, 4)
        assert (px == px[0]).all() and px[0, 0] < px[0, 1] < px[0, 2]  # the clear colour, everywhere
        cmd.close()
        return t

    def descriptor_sets():
        layout = PipelineLayout(ctx, [Binding(0, "uniform_buffer", ("vert",))], 0, (), 8, "a test layout")
        for _ in range(8):
            layout.allocate_set()
        return layout

    def upload():
        img = volume_image(ctx, 16, "r8")
        img.upload(np.zeros((16, 16, 16, 1), np.uint8))
        return img

    def one_time():
        class Done:
            def close(self):
                pass

        with one_time_commands(ctx, "an empty submission"):
            pass
        return Done()

    return target, {
        "uniform buffer": uniform,
        "vertex buffer": lambda: vertex_buffer(ctx, data),
        "index buffer": lambda: index_buffer(ctx, 1000),
        "storage buffer": lambda: storage_buffer(ctx, 1 << 16),
        "3D image + upload": upload,
        "sampler": lambda: Sampler(ctx),
        "command buffer + fence": lambda: CommandBuffer(ctx),
        "one-time submission": one_time,
        "semaphore": lambda: Semaphore(ctx),
        "timestamp queries": lambda: TimestampQueries(ctx),
        "pipeline statistics": lambda: PipelineStatistics(ctx) if "pipelineStatisticsQuery" in ctx.features else Sampler(ctx),
        "shader module": lambda: ShaderModule(ctx, load_spirv("clouds.tese"), "clouds.tese"),
        "layout + descriptor sets": descriptor_sets,
        "compute pipeline": lambda: ComputePipeline(ctx, "fma.comp", [Binding(0, "storage_buffer")], push_size=8, spec={0: 64, 1: 16}),
        "tessellation pipeline": lambda: GraphicsPipeline(
            ctx,
            CLOUD_STAGES,
            target.render_pass,
            GraphicsState(patch_control_points=1, samples=4, **CORNER_INPUT),
            reflected_bindings(load_stage_code()),
            spec={0: 3},
        ),
        "offscreen target + readback": readback_target,
        "noise volume (generated)": lambda: generate(ctx, NoiseParams(size=16, cells=(2,), supersample=1), use_cache=False),
    }


PIPELINE_KINDS = {"compute pipeline", "tessellation pipeline"}


DRIVER_JIT_MB_PER_PIPELINE = 8.5


def test_every_gpu_object_type_is_released(ctx):
    from vkclouds.gpu import live_objects

    target, factories = _factories(ctx)
    report = []
    try:
        for name, make in factories.items():
            for _ in range(5):  # warm-up: driver pools, validation-layer tables, imports
                make().close()
            baseline = live_objects()
            gc.collect()
            before = rss_mb()
            pipelines = name in PIPELINE_KINDS
            rounds = 20 if pipelines else 200
            for i in range(rounds):
                obj = make()
                assert live_objects() != baseline or name == "one-time submission", name
                obj.close()
                obj.close()  # close() is idempotent
                now = live_objects()
                assert now == baseline, f"{name}: round {i} left {now} (baseline {baseline})"
            gc.collect()
            growth = rss_mb() - before
            report.append(f"{name}: {growth:+.2f} MB over {rounds}")
            allowed = 2.0
            if pipelines and ctx.is_cpu:
                # llvmpipe (Mesa 22.3) keeps about 0.4 MB of JIT code per shader stage after
                # vkDestroyPipeline (measured: sky 0.45, noise 4.2 MB a pipeline, tessellation 1.9
                # MB before the sea's shaders, 3.1 - 4.3 MB with them, by host, and 7.6 MB since the
                # cloudscape's code is in them, even specialised out: 11.1 with all of it on;
                # malloc_trim gives nothing back). vkclouds builds pipelines at start-up, once per
                # layer count and on the viewer's F and R keys, never per frame.
                allowed += rounds * DRIVER_JIT_MB_PER_PIPELINE
            assert growth < allowed, f"{name}: RSS grew {growth:.2f} MB over {rounds} create/close rounds (allowed {allowed:.1f})"
    finally:
        target.close()
    print("; ".join(report))


def test_contexts_are_released():
    """Whole contexts (instance, messenger, device, pool) made and closed again and again."""
    from vkclouds.gpu import Context, live_objects

    for _ in range(3):
        Context(validation=True).close()
    baseline = live_objects()
    gc.collect()
    before = rss_mb()
    for _ in range(15):
        c = Context(validation=True)
        c.close()
        c.close()
        assert live_objects() == baseline
    gc.collect()
    assert rss_mb() - before < 4.0, f"RSS grew {rss_mb() - before:.2f} MB over 15 contexts"
