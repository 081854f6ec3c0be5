"""`vkclouds bench noise`: the noise dispatch against same-run baselines (the numpy reference
and an FMA micro-benchmark), medians of repeated runs. Documented in benchmarks/README.md."""

from __future__ import annotations

import datetime
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from vkclouds._version import __version__
from vkclouds.config import Config, apply_overrides
from vkclouds.gpu import Binding, CommandBuffer, ComputePipeline, TimestampQueries, volume_image
from vkclouds.gpu.commands import PipelineStatistics
from vkclouds.gpu.memory import storage_buffer
from vkclouds.noise_params import NoiseParams
from vkclouds.renderer.clouds import PASS_NAMES
from vkclouds.renderer.scene import Scene
from vkclouds.scene.contracts import FMA_PUSH, SINK_BINDING
from vkclouds.shadercheck.check import discover, resolve_toolchain
from vkclouds.shadercheck.tools import TARGET_ENV, tool
from vkclouds.worley.reference import reference_volume
from vkclouds.worley.volume import NoiseGenerator

FMA_ITER = 2048
FMA_CHAINS = 8


def provenance(argv=None, program: str = "vkclouds") -> dict:
    """What a result was measured on and with: the commit of the source tree (with "-dirty" when
    it has changes; None outside a git checkout), the package version, the command, the host's
    processor and cores, and the date (UTC). Every `vkclouds bench ... --json` carries it."""
    root = Path(__file__).resolve().parent.parent
    commit = None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode == 0 and (root / ".git").exists():
            dirty = subprocess.run(
                ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", "vkclouds", "glsl", "spirv"],
                capture_output=True,
                text=True,
                timeout=10,
            )
            commit = head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {
        "commit": commit,
        "version": __version__,
        "command": " ".join([program, *(sys.argv[1:] if argv is None else argv)]),
        "host": f"{cpu}, {os.cpu_count()} logical cores",
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }


def _median(xs):
    return float(statistics.median(xs))


def noise_dispatch(ctx, params: NoiseParams, repeats: int, local_size=None) -> dict:
    gen = NoiseGenerator(ctx, params, local_size)
    image = volume_image(ctx, params.size, params.stored)
    queries = TimestampQueries(ctx, 2)
    cmd = CommandBuffer(ctx)
    gpu, wall = [], []
    try:
        for i in range(repeats + 1):  # the first run includes llvmpipe's lazy shader compile
            t0 = time.perf_counter()
            cmd.begin()
            gen.record(cmd, image, params, queries)
            cmd.end()
            cmd.submit_and_wait("the noise benchmark dispatch")
            w = time.perf_counter() - t0
            if i:
                wall.append(w)
                gpu.append(queries.seconds())
            else:
                first = w
    finally:
        cmd.close()
        queries.close()
        image.close()
        gen.close()
    return {"gpu_s": gpu, "wall_s": wall, "first_wall_s": first, "local_size": list(gen.local)}


def fma_rate(ctx, repeats: int, min_seconds: float = 0.05) -> dict:
    """FMA/s of the micro-benchmark shader (median), sized to run at least ``min_seconds``."""
    pipe = ComputePipeline(
        ctx, "fma.comp", [Binding(SINK_BINDING.binding, "storage_buffer")], push_size=FMA_PUSH.dtype.itemsize, spec={0: 64, 1: FMA_ITER}, max_sets=1
    )
    dset = pipe.layout.allocate_set()
    queries = TimestampQueries(ctx, 2)
    cmd = CommandBuffer(ctx)
    push = np.array((0.9999, 0.0001), FMA_PUSH.dtype).tobytes()
    groups = 64
    sink = None
    try:
        while True:
            if sink is not None:
                sink.close()
            sink = storage_buffer(ctx, groups * 64 * 4, "the FMA benchmark sink")
            dset.write_buffer(SINK_BINDING.binding, sink)
            times = []
            for _ in range(repeats if groups > 64 else 1):
                cmd.begin()
                queries.reset(cmd)
                queries.write(cmd, 0)
                pipe.dispatch(cmd, (groups, 1, 1), dset, push)
                queries.write(cmd, 1)
                cmd.end()
                cmd.submit_and_wait("the FMA benchmark")
                times.append(queries.seconds())
            t = _median(times)
            if t >= min_seconds or groups >= 1 << 22:
                break
            groups = min(1 << 22, groups * max(2, int(min_seconds / max(t, 1e-6)) + 1))
    finally:
        cmd.close()
        queries.close()
        if sink is not None:
            sink.close()
        pipe.close()
    fmas = groups * 64 * FMA_ITER * FMA_CHAINS
    return {"fma_per_s": fmas / t, "gflops": 2 * fmas / t / 1e9, "fma_s": t, "fma_count": fmas}


def numpy_rate(params: NoiseParams, seconds: float) -> dict:
    """Sub-samples/s of the numpy reference, on a volume sized to take about ``seconds``."""
    s = params.supersample

    def run(n):
        p = NoiseParams(
            size=n, cells=tuple(min(c, n // 2) for c in params.cells), supersample=s, seed=params.seed, mapping=params.mapping, format=params.format
        )
        t0 = time.perf_counter()
        reference_volume(p)
        return time.perf_counter() - t0, n**3 * s**3

    t, count = run(8)
    rate = count / t
    n = int(round((seconds * rate / s**3) ** (1 / 3)))
    n = max(8, min(n, params.size))
    if n > 8:
        t, count = run(n)
    return {"numpy_size": n, "numpy_s": t, "numpy_subsamples_per_s": count / t, "numpy_s_per_subsample": t / count}


def command_time(params: NoiseParams, repeats: int = 3) -> float:
    """Median wall time of the whole `vkclouds noise` command (new process, no cache)."""
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "bench.npy")
        cmd = [
            sys.executable,
            "-m",
            "vkclouds",
            "noise",
            "-o",
            out,
            "--no-cache",
            "--size",
            str(params.size),
            "--cells",
            ",".join(map(str, params.cells)),
            "--supersample",
            str(params.supersample),
        ]
        env = dict(os.environ)
        env.pop("VKCLOUDS_VALIDATION", None)
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            times.append(time.perf_counter() - t0)
    return _median(times)


def bench_noise(ctx, params: NoiseParams, repeats: int = 5, numpy_seconds: float = 10.0, whole_command: bool = True, local_size=None) -> dict:
    d = noise_dispatch(ctx, params, repeats, local_size)
    dispatch_s = _median(d["gpu_s"])
    wall_s = _median(d["wall_s"])
    rate = params.subsamples / dispatch_s
    fma = fma_rate(ctx, repeats)
    npy = numpy_rate(params, numpy_seconds) if numpy_seconds > 0 else {}
    result = {
        "device": ctx.device_name,
        "driver": ctx.report.driver,
        "size": params.size,
        "supersample": params.supersample,
        "cells": list(params.cells),
        "subsamples": params.subsamples,
        "repeats": repeats,
        "local_size": d["local_size"],
        "dispatch_s": dispatch_s,
        "dispatch_wall_s": wall_s,
        "first_dispatch_wall_s": d["first_wall_s"],
        "dispatch_s_all": d["gpu_s"],
        "subsamples_per_s": rate,
        **fma,
        "fma_fraction": rate / fma["fma_per_s"],
        "fma_per_subsample": fma["fma_per_s"] / rate,
        **npy,
    }
    if npy:
        result["numpy_ratio"] = rate / npy["numpy_subsamples_per_s"]
    if whole_command:
        result["command_s"] = command_time(params)
    return result


def format_table(r: dict) -> str:
    rows = [
        ("device", f"{r['device']} ({r['driver']})"),
        ("volume", f"{r['size']}^3, cells {','.join(map(str, r['cells']))}, {r['supersample']}^3 sub-samples = {r['subsamples']:,}"),
        ("dispatch (GPU, median)", f"{r['dispatch_s'] * 1e3:.3f} ms over {r['repeats']} runs, workgroup {'x'.join(map(str, r['local_size']))}"),
        ("dispatch (wall, median)", f"{r['dispatch_wall_s'] * 1e3:.3f} ms (first, with lazy compile: {r['first_dispatch_wall_s'] * 1e3:.1f} ms)"),
        ("sub-samples / s", f"{r['subsamples_per_s']:.4g}"),
        ("FMA micro-benchmark", f"{r['fma_per_s']:.4g} FMA/s ({r['gflops']:.1f} GFLOP/s)"),
        ("fma_fraction", f"{r['fma_fraction']:.4f} sub-samples per FMA slot ({r['fma_per_subsample']:.1f} FMA-equivalents per sub-sample)"),
    ]
    if "numpy_ratio" in r:
        rows += [
            ("numpy reference", f"{r['numpy_size']}^3 in {r['numpy_s']:.2f} s = {r['numpy_s_per_subsample'] * 1e6:.3f} us per sub-sample"),
            ("numpy_ratio", f"{r['numpy_ratio']:.0f}x"),
        ]
    if "command_s" in r:
        rows.append(("`vkclouds noise` (whole, no cache)", f"{r['command_s']:.3f} s (median of 3)"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


# ---------------------------------------------------------------- render
RENDER_CAMERAS = {
    "default": [],
    # grazing: just above the cloud tops, looking level across the whole plane to its rim
    "worst": ["camera.position=0,2.5,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-2"],
    # the endless sea from high above, looking down, and from inside the layer, looking level
    "high": ["camera.position=0,80,0", "camera.look_at=none", "camera.yaw=0", "camera.pitch=-35"],
    "level": ["camera.position=0,3,0", "camera.look_at=none", "camera.yaw=30", "camera.pitch=0"],
}
# the cloudscape's looks (default camera), against the seed's carpet in the same run: the defaults
# (formations), the defaults with shadows, and everything (the aperiodic lookup too)
LOOKS = {
    "carpet": ["clouds.formations=0"],
    "formations": [],
    "shadows": ["light.shadows=0.75"],
    "aperiodic": ["clouds.aperiodic=true"],
    "everything": ["clouds.aperiodic=true", "light.shadows=0.75"],
}
# the sea's cost against its radius: the frame at 1 km and 8 km (with the far plane beyond it)
RADIUS_SETS = {1000: ["clouds.far_radius=1000"], 8000: ["clouds.far_radius=8000", "camera.far=8000"]}


def _frame_times(scene, cfgs, frames: int, warmup: int, queries) -> list[tuple[float, float]]:
    """Median GPU and wall ms of ``frames`` frames of each of ``cfgs`` after ``warmup``, frame
    by frame in turn (so that the machine's drift falls on all of them alike)."""
    return _scene_times([(scene, cfg) for cfg in cfgs], frames, warmup, queries)


def _scene_times(runs, frames: int, warmup: int, queries) -> list[tuple[float, float]]:
    """_frame_times of (scene, cfg) pairs: frames of several scenes (other objects) in turn."""
    times = [([], []) for _ in runs]
    for i in range(warmup + frames):
        for (scene, cfg), (gpu, wall) in zip(runs, times, strict=True):
            t0 = time.perf_counter()
            frame = scene.prepare(cfg)
            scene.submit(frame, queries=queries)
            w = time.perf_counter() - t0
            if i >= warmup:
                gpu.append(queries.seconds())
                wall.append(w)
    return [(_median(g) * 1e3, _median(w) * 1e3) for g, w in times]


IN_FLIGHT = 2  # frames the benchmark keeps in flight for its wall time (as the viewer does)


def in_flight_times(scene, cfg, frames: int, warmup: int) -> tuple[float, float]:
    """Median GPU ms of ``frames`` frames of ``cfg`` after ``warmup``, and the median wall ms
    between one submission and the next, with the scene's slots in flight (timestamps a slot,
    read once its frame is done). The wall time a frame takes when the CPU prepares the next one
    while the GPU draws the last."""
    ring = scene.frames
    queries = [TimestampQueries(scene.ctx, 2) for _ in range(ring.slots)]
    try:
        return _in_flight(scene, ring, cfg, frames, warmup, queries)
    finally:
        for q in queries:
            q.close()


def _in_flight(scene, ring, cfg, frames: int, warmup: int, queries) -> tuple[float, float]:
    gpu, stamps = [], []
    for i in range(warmup + frames):
        slot, waited = ring.next_slot()  # the frame that last used this slot is done
        if waited and i - ring.slots >= warmup:
            gpu.append(queries[slot].seconds())
        stamps.append(time.perf_counter())
        scene.submit(scene.prepare(cfg, slot=slot), queries=queries[slot], wait=False)
    stamps.append(time.perf_counter())
    for k, slot in enumerate(ring.finish()):  # the last frames in flight, oldest first
        if warmup + frames - ring.slots + k >= warmup:
            gpu.append(queries[slot].seconds())
    walls = [b - a for a, b in zip(stamps[warmup:-1], stamps[warmup + 1 :], strict=True)]
    return _median(gpu) * 1e3, _median(walls) * 1e3


def _interleaved(scene, runs, frames: int, warmup: int, queries, stamps) -> tuple[dict, list, list]:
    """``runs`` (key, cfg, flat, path) frame by frame in turn: per key the GPU and wall seconds,
    the CPU's part of the first run's frames, and the deferred frames' light pass (ms: its
    render pass, from its draw to its end, from ``stamps``)."""
    times = {key: ([], []) for key, *_ in runs}
    cpu, light = [], []
    for i in range(warmup + frames):
        for key, run_cfg, flat, path in runs:
            t0 = time.perf_counter()
            frame = scene.prepare(run_cfg, flat=flat, path=path)
            prepared = time.perf_counter() - t0
            timed = stamps if path == "deferred" else None
            scene.submit(frame, queries=queries, stamps=timed)
            wall = time.perf_counter() - t0
            if i < warmup:
                continue
            times[key][0].append(queries.seconds())
            times[key][1].append(wall)
            if key is False:  # the CPU's part: culling, uniforms, recording, the submission
                cpu.append(prepared + scene.last_cpu_s)
            if timed is not None:
                steps = stamps.intervals_ms(len(frame.names) + 1)
                light.append(sum(steps[frame.names.index("light") :]))
    return times, cpu, light


def _shade_once(times: dict, light: list, frame_ms: float) -> dict:
    """The floor of a design that lights each pixel once (shade_once_ms: the geometry alone, then
    the light pass), beside the frame (``frame_ms``) and each path's frame, measured in turn."""
    depth_ms = _median(times["depth"][0]) * 1e3
    once = depth_ms + _median(light)
    deferred = _median(times["deferred"][0]) * 1e3
    return {
        "forward_ms": _median(times["forward"][0]) * 1e3,
        "deferred_ms": deferred,
        "deferred_wall_ms": _median(times["deferred"][1]) * 1e3,
        "depth_only_ms": depth_ms,
        "light_pass_ms": _median(light),
        "shade_once_ms": once,
        "frame_shade_once_ratio": frame_ms / once,
        "deferred_shade_once_ratio": deferred / once,
    }


def bench_render(
    ctx,
    *,
    sizes=((1280, 720), (1920, 1080)),
    msaas=(1, 4),
    cameras=("default", "worst"),
    frames: int = 30,
    warmup: int = 5,
    whole_command: bool = True,
    base=None,
) -> dict:
    """Frame times of the cloud scene against the flat, untessellated plane, interleaved frame by
    frame in the same run (medians), with the pipeline statistics of one frame."""
    entries = []
    queries = TimestampQueries(ctx, 2)
    stamps = TimestampQueries(ctx, 1 + len(PASS_NAMES))  # a deferred frame's, one after each step
    stats = PipelineStatistics(ctx)
    try:
        for w, h in sizes:
            for msaa in msaas:
                sized = apply_overrides(base or Config(), [f"render.width={w}", f"render.height={h}", f"render.msaa={msaa}"])
                scene = Scene.open(ctx, sized, slots=IN_FLIGHT)
                # a preset with cloud-material meshes: the same frames without them, in turn
                bare = None
                empty = empty_pass_ms(scene, queries, frames)
                try:
                    if any(o.material == "cloud" for o in sized.objects):
                        bare = Scene.open(ctx, replace(sized, objects=tuple(o for o in sized.objects if o.material != "cloud")))
                    for cam in cameras:
                        cfg = apply_overrides(sized, RENDER_CAMERAS[cam]).validate()
                        # the sea, the flat baseline and (default camera) the sea without its
                        # rings (far_radius = radius: the 1 m plane alone), frame by frame
                        # and the sea of each path (render.shading) and the floor of one that lights
                        # each pixel once: the geometry alone ("depth": no fragment stage), and
                        # the deferred frame's light pass (its render pass, timestamped)
                        runs = [(False, cfg, False, None), (True, cfg, True, None)]
                        if scene.renderer.surface_pass is not None:
                            runs += [(path, cfg, False, path) for path in ("forward", "deferred", "depth")]
                        if cam == "default":
                            off = apply_overrides(cfg, [f"clouds.far_radius={cfg.clouds.radius}"]).validate()
                            runs.append(("rings off", off, False, None))
                        times, cpu, light = _interleaved(scene, runs, frames, warmup, queries, stamps)
                        frame = scene.prepare(cfg)
                        scene.submit(frame, stats=stats)
                        st = stats.results()
                        # what the culling pass chose for this frame, read before other frames reuse the slot
                        chosen = {"tessellated_patches": frame.near, "far_patches": frame.far, "ring_cells": frame.ring_cells}
                        gpu, wall = _median(times[False][0]), _median(times[False][1])
                        # and with two frames in flight: the wall time a frame takes when the CPU
                        # prepares the next one while the GPU draws (what a game loop sees; on
                        # lavapipe the two frames share the CPU's cores, and one at a time is faster)
                        flight_gpu, flight_wall = in_flight_times(scene, cfg, frames, warmup)
                        flat_gpu, flat_wall = _median(times[True][0]), _median(times[True][1])
                        extra = {}
                        if cam == "default":
                            # and the sea at 1 km against 8 km, in the same run
                            off_gpu, off_wall = _median(times["rings off"][0]) * 1e3, _median(times["rings off"][1]) * 1e3
                            by_radius = dict(
                                zip(
                                    RADIUS_SETS,
                                    _frame_times(
                                        scene, [apply_overrides(cfg, sets).validate() for sets in RADIUS_SETS.values()], frames, warmup, queries
                                    ),
                                    strict=True,
                                )
                            )
                            # the rings of the other clouds.ring_cell (a second scene: its own ring
                            # mesh), against its own plane alone, frame by frame
                            other = 4 if cfg.clouds.ring_cell == 2 else 2
                            alt_cfg = apply_overrides(cfg, [f"clouds.ring_cell={other}"]).validate()
                            alt = Scene.open(ctx, alt_cfg)
                            try:
                                alt_off = apply_overrides(alt_cfg, [f"clouds.far_radius={cfg.clouds.radius}"]).validate()
                                (alt_ms, alt_wall), (alt_off_ms, _) = _scene_times([(alt, alt_cfg), (alt, alt_off)], frames, warmup, queries)
                            finally:
                                alt.close()
                            # the cloudscape's look against the seed's carpet (each its own
                            # scene: the look is compiled into the pipelines), frame by frame
                            looks = {name: apply_overrides(cfg, sets).validate() for name, sets in LOOKS.items()}
                            scenes = {name: Scene.open(ctx, c) for name, c in looks.items()}
                            try:
                                by_look = dict(zip(LOOKS, _scene_times([(scenes[n], looks[n]) for n in LOOKS], frames, warmup, queries), strict=True))
                            finally:
                                for sc in scenes.values():
                                    sc.close()
                            carpet_ms = by_look["carpet"][0]
                            extra = {
                                **{f"{name}_ms": ms for name, (ms, _) in by_look.items()},
                                **{f"{name}_cost": by_look[name][0] / carpet_ms - 1.0 for name in LOOKS if name != "carpet"},
                                "other_ring_cell": other,
                                "other_ring_cell_ms": alt_ms,
                                "other_ring_cell_fps": 1e3 / alt_wall,
                                "other_rings_ratio": alt_ms / alt_off_ms,
                                "rings_off_ms": off_gpu,
                                "rings_off_wall_ms": off_wall,
                                "rings_ratio": gpu * 1e3 / off_gpu,
                                "radius_1km_ms": by_radius[1000][0],
                                "radius_8km_ms": by_radius[8000][0],
                                "radius_ratio": by_radius[8000][0] / by_radius[1000][0],
                            }
                        if light:
                            extra |= _shade_once(times, light, gpu * 1e3)
                        if bare is not None:
                            (with_ms, _), (off_ms, off_wall) = _scene_times([(scene, cfg), (bare, cfg)], frames, warmup, queries)
                            extra |= {
                                "meshes_ms": with_ms,
                                "meshes_off_ms": off_ms,
                                "meshes_off_wall_ms": off_wall,
                                "mesh_cost": with_ms / off_ms - 1.0,
                            }
                        entries.append(
                            {
                                "width": w,
                                "height": h,
                                "msaa": msaa,
                                "camera": cam,
                                "fps": 1.0 / wall,
                                "frame_ms": gpu * 1e3,
                                "wall_ms": wall * 1e3,
                                "in_flight": IN_FLIGHT,
                                "in_flight_wall_ms": flight_wall,
                                "in_flight_fps": 1e3 / flight_wall,
                                "in_flight_frame_ms": flight_gpu,
                                "wall_gpu_ratio": flight_wall / (gpu * 1e3),
                                "cpu_ms": _median(cpu) * 1e3,
                                "flat_ms": flat_gpu * 1e3,
                                "flat_wall_ms": flat_wall * 1e3,
                                "flat_ratio": gpu / flat_gpu,
                                "tess_eval_invocations": st["tess_eval_invocations"],
                                "primitives": st["clipping_invocations"],
                                **chosen,
                                "frames": frames,
                                "empty_pass_ms": empty,
                                **extra,
                            }
                        )
                finally:
                    scene.close()
                    if bare is not None:
                        bare.close()
    finally:
        stats.close()
        queries.close()
        stamps.close()
    result = {"device": ctx.device_name, "driver": ctx.report.driver, "entries": entries}
    if whole_command:
        result["capture_command_s"] = capture_command_time()
    return result


def empty_pass_ms(scene, queries, frames: int) -> float:
    """Median GPU time of the same render pass with nothing drawn (clears, MSAA resolve, store):
    the floor under any frame at this size and sample count."""
    cmd, target, times = scene.cmd, scene.target, []
    for i in range(frames + 3):
        cmd.begin()
        queries.reset(cmd)
        queries.write(cmd, 0, stage="top")
        target.begin(cmd, (0.0, 0.0, 0.0, 1.0))
        target.end(cmd)
        queries.write(cmd, 1)
        cmd.end()
        cmd.submit_and_wait("an empty render pass")
        if i >= 3:
            times.append(queries.seconds())
    return _median(times) * 1e3


def capture_command_time(repeats: int = 3) -> float:
    """Median wall time of a whole default `vkclouds capture` (new process; the noise cache warm)."""
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "bench.png")
        cmd = [sys.executable, "-m", "vkclouds", "capture", "-o", out]
        env = dict(os.environ)
        env.pop("VKCLOUDS_VALIDATION", None)
        subprocess.run(cmd, check=True, capture_output=True, env=env)  # warms the noise cache
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            times.append(time.perf_counter() - t0)
    return _median(times)


def format_render_table(r: dict) -> str:
    head = (
        f"{'size':>10} {'msaa':>4} {'camera':>8} {'fps':>6} {'frame ms':>9} {'wall ms':>8} {'cpu ms':>7} {'flat ms':>8} {'ratio':>6} "
        f"{'empty ms':>8} {'TES inv':>8} {'prims':>7} {'tess/far patches':>17}"
    )
    lines = [f"device: {r['device']} ({r['driver']})", head]
    for e in r["entries"]:
        lines.append(
            f"{e['width']:>5}x{e['height']:<4} {e['msaa']:>4} {e['camera']:>8} {e['fps']:>6.1f} {e['frame_ms']:>9.2f} {e['wall_ms']:>8.2f} {e['cpu_ms']:>7.2f} "
            f"{e['flat_ms']:>8.2f} {e['flat_ratio']:>6.2f} {e.get('empty_pass_ms', float('nan')):>8.3f} {e['tess_eval_invocations']:>8} {e['primitives']:>7} "
            f"{e['tessellated_patches']:>8}/{e['far_patches']:<8}"
        )
    for e in r["entries"]:
        if "rings_ratio" in e:
            lines.append(
                f"{e['width']}x{e['height']} msaa {e['msaa']} default: rings off {e['rings_off_ms']:.2f} ms, "
                f"rings_ratio {e['rings_ratio']:.2f}; far_radius 1 km {e['radius_1km_ms']:.2f} ms, "
                f"8 km {e['radius_8km_ms']:.2f} ms (ratio {e['radius_ratio']:.2f}); clouds.ring_cell={e['other_ring_cell']}: "
                f"{e['other_ring_cell_ms']:.2f} ms, {e['other_ring_cell_fps']:.1f} fps, rings_ratio {e['other_rings_ratio']:.2f}"
            )
    for e in r["entries"]:
        if "carpet_ms" in e:
            costs = ", ".join(f"{name} {e[name + '_ms']:.2f} ms ({100 * e[name + '_cost']:+.1f}%)" for name in LOOKS if name != "carpet")
            lines.append(f"{e['width']}x{e['height']} msaa {e['msaa']} default, against the carpet's {e['carpet_ms']:.2f} ms: {costs}")
    for e in r["entries"]:
        if "shade_once_ms" in e:
            lines.append(
                f"{e['width']}x{e['height']} msaa {e['msaa']} {e['camera']}: forward {e['forward_ms']:.2f} ms, deferred "
                f"{e['deferred_ms']:.2f} ms; shade_once_ms {e['shade_once_ms']:.2f} (geometry alone {e['depth_only_ms']:.2f} + light pass "
                f"{e['light_pass_ms']:.2f}); frame/shade_once {e['frame_shade_once_ratio']:.2f}, deferred/shade_once {e['deferred_shade_once_ratio']:.2f}"
            )
    for e in r["entries"]:
        if "mesh_cost" in e:
            lines.append(
                f"{e['width']}x{e['height']} msaa {e['msaa']} {e['camera']}: cloud meshes {e['meshes_ms']:.2f} ms against "
                f"{e['meshes_off_ms']:.2f} ms without them (mesh_cost {100 * e['mesh_cost']:+.1f}%)"
            )
    if "capture_command_s" in r:
        lines.append(f"whole `vkclouds capture` (1280x720, 4x MSAA, warm noise cache): {r['capture_command_s']:.3f} s (median of 3)")
    return "\n".join(lines)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bench_check_shaders(folder, *, jobs: int | None = None, repeats: int = 3, device: bool = True, toolchains=("auto",)) -> dict:
    """`vkclouds check-shaders` on ``folder`` (whole commands, new processes) against a plain
    parallel ``glslangValidator -V`` loop over the same stage files on the same cores, in the same
    run: cold without the device (with each of ``toolchains``), cold with it, and warm (nothing
    changed, from the cache); wall time, and the CPU time (user + system) of every process. The
    runs with the device and the warm ones take the default toolchain (auto, ``auto_toolchain``)."""
    found = discover([folder])
    workers = jobs or os.cpu_count() or 1
    glslang = tool("glslangValidator")

    def baseline() -> float:
        with tempfile.TemporaryDirectory() as tmp:

            def one(item):
                i, (path, stage) = item
                subprocess.run(
                    [
                        glslang,
                        "-V",
                        "--target-env",
                        TARGET_ENV,
                        "-S",
                        stage,
                        f"-I{path.parent / 'include'}",
                        "-o",
                        str(Path(tmp) / f"{i}.spv"),
                        str(path),
                    ],
                    capture_output=True,
                )

            t0, c0 = time.perf_counter(), _children_cpu()
            with ThreadPoolExecutor(max_workers=workers) as pool:
                list(pool.map(one, enumerate(found.shaders)))
            cpu["glslang_loop_cpu_s"].append(_children_cpu() - c0)
            return time.perf_counter() - t0

    def command(*flags, cache: str, cpu_key: str | None = None) -> float:
        env = dict(os.environ, VKCLOUDS_CACHE_DIR=cache)
        t0, c0 = time.perf_counter(), _children_cpu()
        subprocess.run([sys.executable, "-m", "vkclouds", "check-shaders", "-j", str(workers), *flags, str(folder)], capture_output=True, env=env)
        if cpu_key:
            cpu[cpu_key].append(_children_cpu() - c0)
        return time.perf_counter() - t0

    runs: dict[str, list[float]] = {"glslang_loop_s": [], "cold_no_device_s": [], "cold_device_s": [], "warm_s": []}
    cpu: dict[str, list[float]] = {"glslang_loop_cpu_s": []}
    for chain in toolchains:
        cpu[f"cold_no_device_{chain}_cpu_s"] = []
        runs.setdefault(f"cold_no_device_{chain}_s", [])
    with tempfile.TemporaryDirectory() as cache:
        for _ in range(repeats):  # interleaved, so the machine's state is shared
            runs["glslang_loop_s"].append(baseline())
            for chain in toolchains:
                key = f"cold_no_device_{chain}"
                t = command("--no-cache", "--no-device", "--toolchain", chain, cache=cache, cpu_key=f"{key}_cpu_s")
                runs[f"{key}_s"].append(t)
                if chain == toolchains[0]:
                    runs["cold_no_device_s"].append(t)
            if device:
                runs["cold_device_s"].append(command("--no-cache", cache=cache))
        command(*(() if device else ("--no-device",)), cache=cache)  # fill the cache
        for _ in range(repeats):
            runs["warm_s"].append(command(*(() if device else ("--no-device",)), cache=cache))
    out = {k: _median(v) for k, v in runs.items() if v}
    out.update({k: _median(v) for k, v in cpu.items() if v})
    for chain in toolchains:
        out[f"{chain}_cpu_ratio"] = out[f"cold_no_device_{chain}_cpu_s"] / out["glslang_loop_cpu_s"]
    n = len(found.shaders)
    out.update(
        {
            "files": n,
            "jobs": workers,
            "repeats": repeats,
            "includes_skipped": len(found.includes),
            "auto_toolchain": resolve_toolchain("auto"),
            "per_file_ms": out["cold_no_device_s"] / n * 1e3,
            "no_device_ratio": out["cold_no_device_s"] / out["glslang_loop_s"],
        }
    )
    if device:
        out["device_ratio"] = out["cold_device_s"] / out["glslang_loop_s"]
    return out
