#!/usr/bin/env python3
"""The inspector panel's CPU cost without a window: building a frame of the panel (ImGui, from
the schema: vkclouds/inspector.py) and recording its pass (vkclouds/renderer/ui.py) into an
offscreen target, medians over --frames frames: with the pointer moving over the panel (ImGui
builds a frame every frame) and idle (it builds four a second; the frames between draw the last
one again); and the pass's GPU time (timestamps around it). In the viewer the same work shows as `ui` in
`vkclouds view --stats`; on a CPU device it shares the cores with the rasteriser's threads.

    python benchmarks/bench_ui.py --width 1280 --height 720 --frames 200
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from vkclouds.config import Config
from vkclouds.gpu import CommandBuffer, Context
from vkclouds.gpu.commands import TimestampQueries
from vkclouds.gpu.targets import OffscreenTarget, vk_layout
from vkclouds.inspector import Inspector
from vkclouds.renderer.ui import UiPass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--frames", type=int, default=200)
    args = ap.parse_args()
    ctx = Context()
    ins = Inspector(args.width, args.height)
    fmt = "VK_FORMAT_B8G8R8A8_SRGB"
    target = OffscreenTarget(ctx, args.width, args.height, samples=1, color_format=fmt)
    ui = UiPass(ctx, fmt, [target.color.view], args.width, args.height, vk_layout("VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL"), slots=1)
    stamps, first = TimestampQueries(ctx, 2), CommandBuffer(ctx)
    try:
        cfg = Config()
        for _ in range(3):
            ins.frame(cfg, 1 / 60, args.width, args.height)
        ui.upload_atlas(ins.atlas_pending if ins.atlas_pending is not None else np.zeros((1, 1, 4), np.uint8))
        results = {}
        for case in ("pointer moving", "idle"):
            build, record = [], []
            for i in range(args.frames):
                ins.frame_ms.append(16.0)
                if case == "pointer moving":  # input every frame: ImGui builds every frame
                    ins.mouse_pos(100.0 + i % 50, 300.0)
                t0 = time.perf_counter()
                _, draw = ins.frame(cfg, 1 / 60, args.width, args.height)
                t1 = time.perf_counter()
                ui.record(0, 0, draw)
                t2 = time.perf_counter()
                build.append(t1 - t0)
                record.append(t2 - t1)
            results[case] = (statistics.median(build) * 1e3, statistics.median(record) * 1e3, ins.builds)
        # the pass on the device: a stamp before it (a command buffer of its own) and after it
        gpu = []
        for _ in range(min(args.frames, 60)):
            _, draw = ins.frame(cfg, 1 / 60, args.width, args.height)
            first.begin()
            stamps.reset(first)
            stamps.write(first, 0)
            first.end()
            first.submit("the panel's pass", after=[ui.record(0, 0, draw, timestamps=stamps, stamp=1)])
            first.wait_done()
            gpu.append(stamps.intervals_ms(2)[0])
        print(f"{ctx.device_name}: panel {args.width}x{args.height}, its sections closed, medians of {args.frames} frames")
        print(f"  the pass on the device: {statistics.median(gpu[3:] or gpu):.3f} ms")
        built = 0
        for case, (b, r, builds) in results.items():
            print(f"  {case}: build {b:.3f} ms, record {r:.3f} ms, together {b + r:.3f} ms ({builds - built} ImGui frames built)")
            built = builds
    finally:
        first.close()
        stamps.close()
        ui.close()
        target.close()
        ins.close()
        ctx.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
