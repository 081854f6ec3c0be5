"""`vkclouds` command line: capture | view | noise | params | presets | devices | check-shaders |
bench. Each command parses its arguments and calls a module (jobs, viewer, shadercheck,
bench, worley.volume); output paths are checked before any GPU work.

Every vkclouds error becomes one stderr line and exit status 2 (3 for validation messages
under strict validation); a bug prints one line too, with the traceback only under -v.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import re
import signal
import sys
import threading
from dataclasses import replace

from vkclouds import jobs
from vkclouds._version import __version__
from vkclouds.bench import RENDER_CAMERAS, bench_check_shaders, bench_noise, bench_render, format_render_table, format_table, provenance
from vkclouds.config import params_markdown, resolve, schema, schema_rows, set_items
from vkclouds.errors import ConfigError, UsageError, VkcloudsError
from vkclouds.extras import need
from vkclouds.noise_params import NoiseParams
from vkclouds.presets import BUILTIN, describe, load_preset, preset_sets, preset_text
from vkclouds.preview import preview
from vkclouds.progress import set_quiet
from vkclouds.scene.skybox import CONVENTIONS
from vkclouds.schema import fmt_num
from vkclouds.shadercheck.check import EXIT_ERRORS, EXIT_OK, check_shaders, depfile_inputs, depfile_text, list_programs, load_config
from vkclouds.shadercheck.report import WRITERS
from vkclouds.shadercheck.suggest import programs_block, suggest_programs
from vkclouds.shadercheck.tools import STAGES, TARGET_ENVS, printable
from vkclouds.viewer import Viewer
from vkclouds.volume_bake import parse_region
from vkclouds.writers import check_writable, write_bytes

log = logging.getLogger("vkclouds")


# ---------------------------------------------------------------- helpers
def _int_list(text: str, what: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} must be comma-separated integers like 8 or 4,8,16,32, got {text!r}") from None
    return vals


def number(lo: float, hi: float, *, integer: bool = False, lo_open: bool = False):
    """An argparse ``type``: a finite number (an integer with ``integer``) from ``lo`` to ``hi``
    (``lo`` itself excluded with ``lo_open``); NaN, inf and anything else is a usage error."""

    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{'an integer' if integer else 'a number'} is needed, got {text!r}") from None
        if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
            fmt = str if integer else "{:g}".format
            span = f"above {fmt(lo)} and at most {fmt(hi)}" if lo_open else f"from {fmt(lo)} to {fmt(hi)}"
            raise argparse.ArgumentTypeError(f"must be {'an integer' if integer else 'a number'} {span}, got {text!r}")
        return v

    parse.__name__ = "integer" if integer else "number"
    return parse


def check_output_path(path: str, kind: str | None = None) -> None:
    """Refuse an output before doing any GPU work: see vkclouds.writers.check_writable."""
    check_writable(path, kind)


def _context(args, noise_format: str | None = None, **kw):
    """The Vulkan context for a command: one that renders, or one that generates a noise volume
    of ``noise_format`` (jobs.open_context)."""
    return jobs.open_context(True if args.validation else None, args.gpu, noise_format=noise_format, **kw)


# ---------------------------------------------------------------- commands
def cmd_devices(args) -> int:
    lines, usable = jobs.device_lines(args.gpu or os.environ.get("VKCLOUDS_GPU"))
    for line in lines:
        print(line)
    return 0 if usable else 2


def noise_params_from_args(args):
    """Flags given on the command line win; the rest come from the preset's [noise] section, or
    the defaults (one channel of 8 cells; the format follows noise.params.default_format)."""
    base = NoiseParams()
    if args.preset:
        base = load_preset(args.preset).noise
    given = {
        "size": args.size,
        "supersample": args.supersample,
        "seed": args.seed,
        "mapping": args.mapping,
        "format": args.format,
        "cells": _int_list(args.cells, "--cells") if args.cells is not None else None,
        "invert": True if args.invert else None,
    }
    return replace(base, **{k: v for k, v in given.items() if v is not None})


def cmd_noise(args) -> int:
    request = jobs.NoiseRequest(
        noise_params_from_args(args),
        args.output,
        mips=args.mips,
        as_float=args.float,
        compress=args.compress,
        preview=args.preview,
        use_cache=not args.no_cache,
        voxel=args.voxel,
    )
    for line in request.validate().run(lambda fmt: _context(args, fmt), note=_stderr):
        print(line)
    return 0


def cmd_params(args) -> int:
    rows = schema_rows()
    if args.json:
        print(json.dumps(rows, indent=1))
    elif args.markdown:
        print(params_markdown(), end="")
    else:
        w = max(len(r["key"]) for r in rows)
        for r in rows:
            span = f" [{r['range']}]" if r["range"] else ""
            unit = f" {r['unit']}" if r["unit"] else ""
            print(f"{r['key']:<{w}}  {r['type']:<9} {r['default']}{unit}{span}  {r['doc']}")
    return 0


def cmd_presets(args) -> int:
    for name, text in describe():
        print(f"{name:<10} {text}")
    return 0


def cmd_check_shaders(args) -> int:
    fmt = "json" if args.json else args.format
    if args.list_programs:  # the grouping used, and nothing compiled
        for files in list_programs(args.paths, stage=args.stage, config=load_config(args.config)):
            print(" + ".join(files))
        return EXIT_OK
    if args.suggest_programs:  # compiled and reflected, proposed as a block: nothing linked from it
        return _suggest_programs(args)
    if fmt == "sarif":  # before any compiling: the report's libraries are an extra
        need("sarif_om", "check-shaders --format sarif")
        need("jschema_to_python.to_json", "check-shaders --format sarif")
    if args.depfile:
        check_writable(args.depfile)
    if args.source_root is not None and not os.path.isdir(args.source_root):
        raise ConfigError(f"check-shaders: --source-root {args.source_root}: not a folder")
    cfg = load_config(args.config)
    if args.depfile:  # the inputs named on the command line, before any work
        _refuse_depfile_on_input(args.depfile, [p for p in args.paths if os.path.isfile(p)], [cfg.source] if cfg.source else [])
    try:
        report = check_shaders(
            args.paths,
            **_compile_options(args),
            use_device=not args.no_device,
            gpu=args.gpu,
            config=cfg,
            progress=args.format == "text",
            werror=args.werror,
            performance=args.performance_warnings,
        )
    except (KeyboardInterrupt, Terminated) as exc:  # stopped: what was finished, then exit 130/143 (main)
        partial = getattr(exc, "report", None)
        if partial is not None:
            _write_report(partial, fmt)
        raise
    status = EXIT_ERRORS if report.failed else EXIT_OK
    report.source_root = args.source_root
    if args.depfile:  # for build systems: re-run when a shader, an include or the config changes
        target = args.depfile_target or (args.depfile[:-2] if args.depfile.endswith(".d") else args.depfile + ".stamp")
        _refuse_depfile_on_input(args.depfile, depfile_inputs(report), [cfg.source] if cfg.source else [])
        write_bytes(args.depfile, depfile_text(report, target, cfg).encode())
    _write_report(report, fmt)
    return status


def _compile_options(args) -> dict:
    """What check-shaders' flags say of compiling, for a check and for --suggest-programs alike."""
    return {
        "include_dirs": args.include,
        "defines": args.define,
        "stage": args.stage,
        "target_env": args.target_env,
        "jobs": args.jobs,
        "use_cache": not args.no_cache,
        "toolchain": args.toolchain,
    }


def _suggest_programs(args) -> int:
    cfg = load_config(args.config)
    s = suggest_programs(args.paths, config=cfg, **_compile_options(args))
    print(programs_block(s, cfg), end="")
    _stderr(
        f"check-shaders: {len(s.chains)} chain(s) proposed, linked only once they are in [programs]; "
        f"{len(s.alone)} stage file(s) in no program and no chain, {len(s.broken)} that do not compile"
    )
    return EXIT_OK


def _refuse_depfile_on_input(depfile: str, shaders, configs) -> None:
    """A depfile written over a shader, an include or the config would destroy what it lists."""
    here = os.path.realpath(depfile)
    for kind, paths in (("a shader or include it checks", shaders), ("its config", configs)):
        for p in paths:
            if os.path.realpath(p) == here:
                raise ConfigError(f"check-shaders: --depfile {printable(depfile)} is {kind}: give the depfile another name")


def _write_report(report, fmt: str) -> None:
    try:
        for note in (report.note, report.link_note, report.config_note):
            if note:
                _stderr(f"check-shaders: {note}")
        sys.stdout.write(WRITERS[fmt](report))
        # the summary comes last: on stdout after text and annotations, on stderr after a document
        print(report.summary(), file=sys.stdout if fmt in ("text", "github") else sys.stderr, flush=True)
    except BrokenPipeError:  # `check-shaders ... | head`: the reader has gone; end quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _vec3(text: str, what: str) -> tuple[float, float, float]:
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) and abs(v) <= 1e6 for v in vals):
        raise ConfigError(f"{what} must be three comma-separated finite numbers (at most 1e6 in size) like 0,12,0, got {text!r}")
    return vals


def _bake_scale(text: str) -> tuple[float, float, float]:
    """bake-mesh's --scale: one factor or three, each finite and from 1e-4 to 1e4 in size (a
    factor of 0 flattens the mesh into no triangles; the objects' scale has the same floor)."""
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) not in (1, 3) or not all(math.isfinite(v) and 1e-4 <= abs(v) <= 1e4 for v in vals):
        raise ConfigError(
            f"--scale must be one number or three comma-separated (X,Y,Z), each from 1e-4 to 1e4 in size (negative mirrors), got {printable(text)!r}"
        )
    return vals * 3 if len(vals) == 1 else vals


def config_from_args(args):
    """The render config: the preset's, with the flags given (none has a default of its own) and
    --set overrides, through the boundary the API uses too (config.resolve)."""
    if args.look_at and (args.yaw is not None or args.pitch is not None):
        raise ConfigError("give either --look-at or --yaw/--pitch, not both")
    named = [
        (SCENE_FLAGS[f"--{a.replace('_', '-')}"], v, False) for a in ("view", "display", "ocio_config") if (v := getattr(args, a, None)) is not None
    ]
    base = load_preset(args.preset)
    if getattr(args, "bookmark", None) is not None:
        base = with_bookmark(base, args.bookmark)
    return resolve(
        base,
        overrides=named + set_items(args.set),
        width=args.width,
        height=args.height,
        msaa=args.msaa,
        time=args.time,
        position=_vec3(args.camera, "--camera") if args.camera else None,
        look_at=_vec3(args.look_at, "--look-at") if args.look_at else None,
        yaw=args.yaw,
        pitch=args.pitch,
        fov=args.fov,
        seed=args.seed,
    )


def with_bookmark(cfg, name: str):
    """``cfg`` seen from its bookmark ``name`` (its camera and time; flags still override)."""
    for b in cfg.bookmarks:
        if b.name == name:
            cam = replace(cfg.camera, position=b.position, look_at=None, yaw=b.yaw, pitch=b.pitch)
            return replace(cfg, camera=cam, render=replace(cfg.render, time=b.time))
    have = ", ".join(b.name for b in cfg.bookmarks) or "none"
    raise ConfigError(f"--bookmark {name!r}: the preset has no such bookmark (it has: {have})")


def capture_request(args) -> jobs.CaptureRequest:
    """`vkclouds capture`'s flags as the request they make (jobs.CaptureRequest checks them)."""
    return jobs.CaptureRequest(
        cfg=config_from_args(args),
        output=args.output,
        cubemap=args.cubemap,
        panorama=args.panorama,
        frames=args.frames,
        duration=args.duration,
        fps=args.fps,
        shard=args.shard,
        shard_count=args.shard_count,
        compress=args.compress,
        mips=args.mips,
        hdr=args.hdr,
        convention=args.convention,
        aov=args.aov,
        use_cache=not args.no_cache,
    )


def cmd_capture(args) -> int:
    print(capture_request(args).validate().run(lambda: _context(args), note=_stderr))
    return 0


def cmd_encode(args) -> int:
    print(jobs.EncodeRequest(args.pattern, args.output, args.fps, allow_gaps=args.allow_gaps).run())
    return 0


def cmd_bake_mesh(args) -> int:
    request = jobs.BakeRequest(
        resolve(load_preset(args.preset), overrides=set_items(args.set)).validate(),
        args.mesh,
        args.output,
        frames=args.frames,
        time=args.time,
        fps=args.fps,
        scale=_bake_scale(args.scale),
        edge=args.edge,
        displacement=args.displacement,
        sequence=args.sequence,
        use_cache=not getattr(args, "no_cache", False),
    )
    print(request.validate().run(lambda: _context(args)))
    return 0


def cmd_bake_volume(args) -> int:
    lo, hi = parse_region(args.region)
    request = jobs.VolumeBakeRequest(
        resolve(load_preset(args.preset), overrides=set_items(args.set)).validate(),
        args.output,
        lo,
        hi,
        args.voxel,
        time=args.time,
        up=args.up,
        use_cache=not getattr(args, "no_cache", False),
    )
    print(request.run(lambda: _context(args)))
    return 0


def cmd_preview(args) -> int:
    preview(args.files, three=args.three, port=args.port, browser=not args.no_browser, say=lambda line: print(line, flush=True))
    return 0


def cmd_view(args) -> int:
    need("glfw", "the viewer")  # before any GPU work: the window library is an extra
    cfg = config_from_args(args)
    if args.screenshot:
        check_output_path(args.screenshot, "still")
    if args.save_preset:
        if not args.save_preset.lower().endswith(".toml"):
            raise ConfigError(f"--save-preset writes a TOML preset: give a name ending in .toml, got {printable(args.save_preset)}")
        check_writable(args.save_preset)
        if args.screenshot and os.path.realpath(args.screenshot) == os.path.realpath(args.save_preset):
            raise ConfigError(f"--save-preset and --screenshot name one file ({printable(args.save_preset)}): give them two names")

    msaa = args.msaa or (cfg.render.msaa if preset_sets(args.preset, "render.msaa") else None)
    viewer = Viewer(
        cfg,
        vsync=not args.no_vsync,
        msaa=msaa,
        fps_cap=args.fps_cap,
        frames=args.frames,
        screenshot=args.screenshot,
        paused=args.paused,
        validation=True if args.validation else None,
        gpu=args.gpu,
        ui=not args.no_ui,
        screenshot_ui=args.screenshot_ui,
    )
    result = viewer.run()
    if args.save_preset:  # the state on exit, as a preset `capture --preset` renders the same
        write_bytes(args.save_preset, preset_text(viewer.state(result["width"], result["height"]), "saved from vkclouds view").encode())
        print(f"preset: {args.save_preset}", flush=True)
    x, y, z = result["camera"]
    print(
        f"camera {x:.3f},{y:.3f},{z:.3f} yaw {result['yaw']:.2f} pitch {result['pitch']:.2f} time {result['time']:.3f}; "
        f"{result['frames']} frames at {result['width']}x{result['height']}, {result['msaa']}x MSAA, {result['present_mode']}"
    )
    if args.stats:
        parts = ", ".join(f"{k} {v:.2f} ms" for k, v in result.get("spent_ms", {}).items())
        print(f"median frame {result['median_frame_s'] * 1e3:.2f} ms = {result['fps']:.1f} fps over {result['stats_frames']} frames ({parts})")
        if result.get("gpu_ms"):
            print("median GPU ms per pass: " + ", ".join(f"{k} {v:.2f}" for k, v in result["gpu_ms"].items()))
            if result.get("gpu_ms_note"):
                print(f"  ({result['gpu_ms_note']})")
        for state, d in result.get("by_panel", {}).items():  # the panel's cost, open against closed, in one run
            gpu = f", GPU frame {d['gpu'][0]:.2f} ms" if "gpu" in d else ""
            own = f", the panel's pass {d['pass'][0]:.2f} ms" if "pass" in d else ""
            print(f"panel {state}: cpu {d['cpu'][0]:.2f} ms{gpu} over {d['cpu'][1]} frames{own}")
    return 0


def cmd_bench_render(args) -> int:
    sizes = []
    for item in args.sizes.split(","):
        try:
            w, h = (int(x) for x in item.lower().split("x"))
        except ValueError:
            raise ConfigError(f"--sizes wants WIDTHxHEIGHT[,...] like 1280x720,1920x1080, got {args.sizes!r}") from None
        sizes.append((w, h))
    msaas = _int_list(args.msaa, "--msaa")
    if any(m not in (1, 4) for m in msaas):
        raise ConfigError(f"--msaa values must be 1 or 4, got {args.msaa!r}")
    cameras = args.cameras.split(",")
    for c in cameras:
        if c not in RENDER_CAMERAS:
            raise ConfigError(f"--cameras: unknown camera {c!r} (known: {', '.join(RENDER_CAMERAS)})")
    with _context(args) as ctx:
        result = bench_render(
            ctx,
            sizes=sizes,
            msaas=msaas,
            cameras=cameras,
            frames=args.frames,
            warmup=args.warmup,
            whole_command=not args.no_command,
            base=load_preset(args.preset),
        )
    print(json.dumps({**provenance(), **result}, indent=2) if args.json else format_render_table(result))
    return 0


def cmd_bench_check_shaders(args) -> int:
    chains = tuple(dict.fromkeys(c.strip() for c in args.toolchains.split(",") if c.strip()))
    for c in chains:
        if c not in ("auto", "system", "cmeel"):
            raise ConfigError(f"bench check-shaders: --toolchains takes auto, system and cmeel, got {c!r}")
    r = bench_check_shaders(args.folder, jobs=args.jobs, repeats=args.repeats, device=not args.no_device, toolchains=chains)
    if args.json:
        print(json.dumps({**provenance(), **r}, indent=2))
    else:
        print(f"{r['files']} shaders, -j {r['jobs']}, medians of {r['repeats']}:")
        print(f"  glslangValidator -V loop   {r['glslang_loop_s']:.2f} s")
        print(f"  cold, --no-device          {r['cold_no_device_s']:.2f} s  ({r['no_device_ratio']:.2f}x the loop, {r['per_file_ms']:.1f} ms a file)")
        if "cold_device_s" in r:
            print(f"  cold, device checks        {r['cold_device_s']:.2f} s  ({r['device_ratio']:.2f}x the loop)")
        print(f"  warm (nothing changed)     {r['warm_s']:.2f} s")
        print(f"  CPU: the loop {r['glslang_loop_cpu_s']:.2f} s", end="")
        for c in chains:
            name = f"{c} ({r['auto_toolchain']})" if c == "auto" else c
            print(f"; --no-device --toolchain {name} {r[f'cold_no_device_{c}_cpu_s']:.2f} s ({r[f'{c}_cpu_ratio']:.2f}x)", end="")
        print()
    return 0


def cmd_bench(args) -> int:
    params = NoiseParams(size=args.size, cells=_int_list(args.cells, "--cells"), supersample=args.supersample).validate()
    local = _int_list(args.local_size, "--local-size") if args.local_size else None
    if local is not None and (len(local) != 3 or min(local) < 1):
        raise ConfigError(f"--local-size must be three positive integers like 64,1,1, got {args.local_size!r}")

    with _context(args, params.stored) as ctx:
        result = bench_noise(ctx, params, repeats=args.repeats, numpy_seconds=args.numpy_seconds, whole_command=not args.no_command, local_size=local)
    print(json.dumps({**provenance(), **result}, indent=2) if args.json else format_table(result))
    return 0


# ---------------------------------------------------------------- parser
# The scene flags of `capture` and `view`, each the parameter it sets: its type, range, choices and
# help come from the schema (vkclouds/config.py), and it has no default of its own, so a preset's
# value holds unless the flag is given (config.resolve applies what was given).
SCENE_FLAGS = {
    "--width": "render.width",
    "--height": "render.height",
    "--msaa": "render.msaa",
    "--time": "render.time",
    "--camera": "camera.position",
    "--look-at": "camera.look_at",
    "--yaw": "camera.yaw",
    "--pitch": "camera.pitch",
    "--fov": "camera.fov",
    "--seed": "noise.seed",
    "--view": "render.view",
    "--display": "render.display",
    "--ocio-config": "render.ocio_config",
}


def add_scene_args(p, *, notes: dict[str, str] | None = None) -> None:
    """The flags `capture` and `view` share (SCENE_FLAGS, then preset and --set); ``notes``: a
    command's own words after a flag's help (what the value means there)."""
    specs = {key: (spec, default) for key, spec, default in schema()}
    for flag, key in SCENE_FLAGS.items():
        spec, default = specs[key]
        if spec.kind in ("vec3", "optvec3"):
            kw = {"metavar": "X,Y,Z"}
            shown = ",".join(fmt_num(x) for x in default)
        elif spec.choices:
            kw = {"type": int if spec.kind == "int" else str, "choices": list(spec.choices)}
            shown = str(default)
        elif spec.kind == "str":
            kw = {"metavar": "NAME" if flag != "--ocio-config" else "FILE"}
            shown = repr(default)
        else:
            kw = {"type": number(spec.lo, spec.hi, integer=spec.kind == "int")}
            shown = fmt_num(default)
        unit = f" ({spec.unit})" if spec.unit and spec.unit not in ("px", "samples") else ""
        extra = f"; {notes[flag]}" if notes and flag in notes else ""
        help_ = f"{spec.doc}{unit}{extra} (default: the preset's {key}; {shown} where a preset leaves it out)"
        p.add_argument(flag, default=None, help=help_.replace("%", "%%"), **kw)
    p.add_argument("--preset", metavar="NAME|FILE", help=f"built-in preset ({', '.join(BUILTIN)}) or a TOML file")
    p.add_argument("--bookmark", metavar="NAME", help="the preset's bookmarked view NAME ([[bookmarks]]: its camera and time)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="any render parameter, e.g. clouds.displacement=4 (repeatable)")


class Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line (UsageError: ``vkclouds: error: ...``, exit 2)
    pointing to ``--help``, instead of a usage block."""

    def error(self, message: str):
        # the line starts "vkclouds: error: " (main); a subcommand's name follows once
        where = self.prog.removeprefix("vkclouds").strip()
        raise UsageError(f"{where + ': ' if where else ''}{message} (see '{self.prog} --help')")


# A value that starts with '-' and is a number or a list of numbers: -11,300,5 or -35 or -.5
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def join_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--camera -11,300,5`` -> ``--camera=-11,300,5``: argparse takes a value that starts with
    '-' for an option unless it is one plain negative number, so coordinate lists need this."""
    takes_value = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            elif action.option_strings and action.nargs is None and action.const is None:
                takes_value.update(o for o in action.option_strings if o.startswith("--"))
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if tok in takes_value and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    common = Parser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help="debug logging")
    common.add_argument(
        "--validation",
        action="store_true",
        default=argparse.SUPPRESS,
        help="enable the Vulkan validation layer (also VKCLOUDS_VALIDATION=1); any message fails the command",
    )
    common.add_argument("--gpu", metavar="NAME", default=argparse.SUPPRESS, help="pick the device whose name contains NAME (also VKCLOUDS_GPU)")
    common.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="no progress bars (they show only on a terminal anyway; also VKCLOUDS_QUIET=1)",
    )

    ap = Parser(prog="vkclouds", description="Stylised, animated Vulkan cloud backgrounds.", parents=[common])
    ap.add_argument("--version", action="version", version=f"vkclouds {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "devices",
        parents=[common],
        help="list Vulkan devices and whether each is usable",
        description="One line per physical device: name, driver, Vulkan version, usable or why not.",
    )
    p.set_defaults(func=cmd_devices)

    p = sub.add_parser(
        "noise",
        parents=[common],
        help="generate the tileable 3D Worley noise volume",
        description="Generate the tileable Worley volume on the GPU and write it as .npy ([z, y, x(, channel)]), "
        "a KTX2 or DDS 3D texture, a PNG or EXR slice atlas, raw bytes, or OpenVDB grids.",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="PATH",
        help="output: .npy, .ktx2 or .dds (3D textures), .png or .exr (slice atlas + .json; .exr keeps half floats), .raw (little-endian, + .json), "
        ".vdb (OpenVDB float grids: density, octave_1 ..)",
    )
    p.add_argument("--voxel", type=float, default=None, metavar="M", help="a .vdb's voxel size in metres (default 1 / --size: the tile 1 m across)")
    p.add_argument("--mips", action="store_true", help="a full mip chain (.ktx2, .dds); every level tiles")
    p.add_argument(
        "--compress",
        metavar="LIST",
        help="zstd (KTX2 supercompression), bc4 (one channel: --format r8) or bc7 (--format rgba8) blocks for .ktx2 and .dds; comma-combined, e.g. bc4,zstd",
    )
    p.add_argument("--size", type=number(4, 65536, integer=True), default=None, help="voxels per axis (default 128)")
    p.add_argument("--cells", default=None, help="cell count (tiling period) per channel: 8, or 4,8,16,32 for 4 octaves")
    p.add_argument(
        "--supersample", type=number(1, 8, integer=True), default=None, help="sub-samples per axis per voxel, 1-8 (default 5: 125 a voxel)"
    )
    p.add_argument("--seed", type=number(0, 2**64 - 1, integer=True), default=None)
    p.add_argument("--mapping", choices=["cos", "linear"], default=None, help="cos(d) round gradient (default) or 1 - d")
    p.add_argument("--invert", action="store_true", help="store 1 - value")
    p.add_argument(
        "--format",
        choices=["auto", "r8", "rgba8", "r16f", "rgba16f", "r32f", "rgba32f"],
        default=None,
        help="stored format (default auto: r16f for one channel, rgba16f for several)",
    )
    p.add_argument("--float", action="store_true", help="write float32 values instead of the stored format")
    p.add_argument("--preview", metavar="PNG", help="also write a PNG of a few slices side by side")
    p.add_argument("--no-cache", action="store_true", help="regenerate even if a cached volume matches")
    p.add_argument("--preset", metavar="NAME|FILE", help="take the parameters not given here from a preset's [noise] section")
    p.set_defaults(func=cmd_noise)

    p = sub.add_parser(
        "params",
        parents=[common],
        help="list every parameter: key, type, default, range, unit and doc",
        description="Every key that --set and presets take, with its type, default, range, unit and what it does.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON list")
    p.add_argument("--markdown", action="store_true", help="print the README's table")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser(
        "presets",
        parents=[common],
        help="list the built-in presets",
        description="One line per built-in preset; --preset also takes a TOML file (see README).",
    )
    p.set_defaults(func=cmd_presets)

    p = sub.add_parser(
        "capture",
        parents=[common],
        help="render the clouds offscreen to a PNG",
        description="Render the cloud scene offscreen (no window needed) and write a PNG.",
    )
    p.add_argument("-o", "--output", required=True, metavar="PNG")
    add_scene_args(p, notes={"--time": "of the first frame of an animation"})
    p.add_argument(
        "--duration",
        type=number(0, 1e5, lo_open=True),
        help="an animation of this many seconds: -o ends in .gif, .mp4, .webm, .mkv, .mov or is a pattern like clouds_%%04d.png",
    )
    p.add_argument("--frames", type=number(1, 100000, integer=True), help="an animation of this many frames (instead of --duration)")
    p.add_argument("--fps", type=number(0, 240, lo_open=True), default=30.0, help="frames per second of an animation (default 30)")
    p.add_argument("--no-cache", action="store_true", help="regenerate the noise volume")
    p.add_argument(
        "--cubemap",
        action="store_true",
        help="a skybox: six 90-degree faces of --width x --width from the camera (-o sky.ktx2, or sky_{face}.png for px nx py ny pz nz)",
    )
    p.add_argument(
        "--aov",
        metavar="LIST",
        help="render passes for compositing into one multi-layer .exr: any of depth,normal,mask "
        "(linear depth in m, the geometric world normal, the sea/background/objects/sky mask)",
    )
    p.add_argument("--panorama", action="store_true", help="a skybox: an equirectangular --width x --width/2 panorama")
    p.add_argument("--mips", action="store_true", help="a cube map's mip chain (.ktx2, .dds), filtered in linear light")
    p.add_argument("--hdr", action="store_true", help="a .ktx2 or .dds cube map of half floats, linear and unclipped (R16G16B16A16)")
    p.add_argument(
        "--compress", metavar="LIST", help="a .ktx2 or .dds cube map as bc7 blocks and/or (KTX2) zstd supercompression: bc7, zstd or bc7,zstd"
    )
    p.add_argument(
        "--convention",
        choices=list(CONVENTIONS),
        default="vulkan",
        help="arrange a skybox as an engine samples it: cube faces mirrored or turned, the panorama's centre (README: Engine conventions)",
    )
    p.add_argument(
        "--shard",
        metavar="I/N|auto",
        help="render only frames i with i %% N == I (0-based) of an image sequence, skipping "
        "complete ones; auto: this task's share of a Slurm array or Indexed Job",
    )
    p.add_argument(
        "--shard-count",
        type=number(1, 10**6, integer=True),
        metavar="N",
        help="the number of shards of a Kubernetes Indexed Job (with JOB_COMPLETION_INDEX)",
    )
    p.set_defaults(func=cmd_capture)

    p = sub.add_parser(
        "encode",
        parents=[common],
        help="join an image sequence into a GIF or video",
        description="Join frames 0, 1, ... of an image sequence (e.g. the shards of a batch render) into a GIF or video.",
    )
    p.add_argument("pattern", help="the sequence, like f_%%04d.png or f_{frame:04d}.png")
    p.add_argument("-o", "--output", required=True, metavar="PATH", help=".gif, .mp4, .webm, .mkv or .mov")
    p.add_argument("--fps", type=number(0, 240, lo_open=True), default=30.0, help="frames per second (default 30)")
    p.add_argument("--allow-gaps", action="store_true", help="join the frames there are when some are missing (default: refuse, naming them)")
    p.set_defaults(func=cmd_encode)

    p = sub.add_parser(
        "bake-mesh",
        parents=[common],
        help="bake the cloud material into a mesh (glTF) for engines",
        description="Displace a mesh (a .glb, .gltf or .obj file, or a built-in shape: puff, island, torus) by the cloud "
        "material as the renderer draws it, and write it as binary glTF with its normals and occlusion (vertex colour); "
        "several frames as morph targets or a sequence.",
    )
    p.add_argument("mesh", metavar="IN", help="a .glb, .gltf or .obj file, or puff, island or torus (20 m across at scale 1)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="the baked mesh (with --sequence: a pattern like puff_%%04d.glb)")
    p.add_argument("--time", type=number(-1e6, 1e6), default=0.0, help="the time of the (first) frame, s (default 0)")
    p.add_argument("--frames", type=number(1, 10000, integer=True), default=1, help="frames to bake, 1 / --fps apart (default 1)")
    p.add_argument("--fps", type=number(0, 240, lo_open=True), default=24.0, help="frames per second of an animation (default 24)")
    p.add_argument("--sequence", action="store_true", help="one .glb a frame instead of morph targets")
    p.add_argument("--edge", type=number(0, 1e4, lo_open=True), default=0.25, help="split triangles until no edge is longer, m (default 0.25)")
    p.add_argument("--scale", default="1", metavar="S|X,Y,Z", help="scale the mesh (default 1)")
    p.add_argument("--displacement", type=number(0, 10), default=1.0, help="share of clouds.displacement (default 1)")
    p.add_argument("--preset", metavar="NAME|FILE", help="the noise, layers and scroll to bake with (default: the default preset)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="any render parameter, e.g. clouds.displacement=4 (repeatable)")
    p.set_defaults(func=cmd_bake_mesh, no_cache=False)

    p = sub.add_parser(
        "bake-volume",
        parents=[common],
        help="bake the cloud sea in a box into a fog volume (OpenVDB) for path tracers",
        description="Bake the cloud sea's surface inside a box into a fog volume: dense below the surface, fading over "
        "fog.band up to it, empty above; written as an OpenVDB float grid named density (.vdb) or a .npy of [z, y, x].",
    )
    p.add_argument("-o", "--output", required=True, metavar="OUT.vdb", help=".vdb (OpenVDB fog volume) or .npy")
    p.add_argument("--region", required=True, metavar="X0,Y0,Z0,X1,Y1,Z1", help="the box, world metres (y up), e.g. -100,-20,-100,100,15,100")
    p.add_argument("--voxel", type=float, required=True, metavar="M", help="voxel size, m")
    p.add_argument("--time", type=number(-1e6, 1e6), default=0.0, help="the time to bake, s (default 0)")
    p.add_argument("--up", choices=("y", "z"), default="y", help="the .vdb's up axis: y (vkclouds, Houdini; default) or z (Blender: x, -z, y)")
    p.add_argument("--preset", metavar="NAME|FILE", help="the noise, layers, formations and fog to bake with (default: the default preset)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="any render parameter, e.g. fog.band=5 (repeatable)")
    p.set_defaults(func=cmd_bake_volume, no_cache=False)

    p = sub.add_parser(
        "preview",
        parents=[common],
        help="show exports in three.js: a page served here, opened in the browser",
        description="Serve a page that shows cube maps (a .ktx2, or six images as sky_{face}.png), panoramas (.png, .jpg, "
        ".webp, .hdr, .exr), baked glTF (.glb, animated) and noise volumes (.ktx2) in three.js, and open it in the browser. "
        "A file three.js's loaders cannot take is named with the file to give three.js instead.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="exports to show")
    p.add_argument("--three", metavar="DIR", help="serve three.js from this copy of the npm package (offline) instead of the CDN")
    p.add_argument("--port", type=number(0, 65535, integer=True), default=0, help="the port on 127.0.0.1 (default: any free one)")
    p.add_argument("--no-browser", action="store_true", help="print the address only")
    p.set_defaults(func=cmd_preview)

    p = sub.add_parser(
        "view",
        parents=[common],
        help="open the interactive viewer window",
        description="A window with a fly camera and live tuning (press H in it for the keys).",
    )
    add_scene_args(p, notes={"--time": "where the viewer starts", "--msaa": "without a preset that sets it, 1 on lavapipe and 4 on a GPU"})
    p.add_argument("--paused", action="store_true", help="start with time paused")
    p.add_argument("--no-vsync", action="store_true", help="MAILBOX or IMMEDIATE presentation instead of FIFO")
    p.add_argument("--fps-cap", type=number(0, 1000), default=60.0, help="frame-rate cap (default 60; 0: none)")
    p.add_argument("--frames", type=number(0, 10**9, integer=True), default=0, help="quit after N frames (default: when closed)")
    p.add_argument("--screenshot", metavar="PNG", help="save the last frame's view as PNG on exit")
    p.add_argument(
        "--save-preset", metavar="FILE", help="write the state on exit (camera, time, tuned parameters) as a TOML preset for capture --preset"
    )
    p.add_argument("--stats", action="store_true", help="print the median frame rate on exit")
    p.add_argument("--no-ui", action="store_true", help="start without the inspector panel (Tab shows and hides it)")
    p.add_argument(
        "--screenshot-ui", action="store_true", help="screenshots include the panel, as the window shows it (by default they leave it out)"
    )
    p.set_defaults(func=cmd_view, no_cache=False)

    p = sub.add_parser(
        "check-shaders",
        parents=[common],
        help="compile, validate and link GLSL shaders (for CI)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Compile GLSL of every stage (NAME.STAGE or NAME.STAGE.glsl), run spirv-val, link the stages of "
        "each program (same folder and stem), and create the shader modules (and compute pipelines) on a "
        "Vulkan device with validation on. Settings and variant matrices: check-shaders.toml or "
        "[tool.vkclouds.check-shaders] in pyproject.toml.",
        epilog="exit status: 0 every shader passed; 1 a shader has errors; 2 bad usage, a missing tool or an unreadable path",
    )
    p.add_argument("paths", nargs="+", help="GLSL files or folders")
    p.add_argument("-I", dest="include", action="append", default=[], metavar="DIR", help="include directory (repeatable; adds to the config's)")
    p.add_argument(
        "-D", dest="define", action="append", default=[], metavar="NAME[=VALUE]", help="preprocessor macro (repeatable; adds to the config's)"
    )
    p.add_argument("--stage", choices=STAGES, metavar="STAGE", help=f"the stage of files named otherwise ({' '.join(STAGES)})")
    p.add_argument("--target-env", choices=TARGET_ENVS, default=None, help="Vulkan version for glslang and spirv-val (default vulkan1.2)")
    p.add_argument("-j", "--jobs", type=number(1, 1024, integer=True), default=None, metavar="N", help="parallel checks (default: all cores)")
    p.add_argument("--format", choices=("text", "json", "github", "sarif", "junit"), default="text", help="output format (default text)")
    p.add_argument("--json", action="store_true", help="the same as --format json")
    p.add_argument("--config", metavar="FILE", help="a check-shaders.toml or pyproject.toml (default: the one in the current folder)")
    p.add_argument("--no-cache", action="store_true", help="check everything again, and store nothing")
    p.add_argument("--no-device", action="store_true", help="skip the driver checks")
    p.add_argument("--list-programs", action="store_true", help="print the programs the stage files form (what is linked and built) and stop")
    p.add_argument(
        "--suggest-programs",
        action="store_true",
        help="compile every stage file and print, as a [programs] block to paste, the chains whose outputs are exactly the next "
        "stage's inputs, for the files in no program (nothing is linked from it)",
    )
    p.add_argument("--werror", action="store_true", help="the validation layer's warnings fail a file too (by default they are warnings)")
    p.add_argument("--performance-warnings", action="store_true", help="report the validation layer's performance warnings too (off by default)")
    p.add_argument(
        "--depfile",
        metavar="FILE",
        help="write a Makefile-style depfile: the target (FILE without .d) depends on every shader, include and the config",
    )
    p.add_argument("--depfile-target", metavar="NAME", help="the target the depfile names (default: FILE without its .d)")
    p.add_argument("--source-root", metavar="DIR", help="SARIF paths relative to this folder (default: the working directory)")
    p.add_argument(
        "--toolchain",
        choices=["auto", "system", "cmeel"],
        default=None,
        help="auto (default): cmeel where the toolchain extra is installed, else system; system: glslangValidator and spirv-val "
        "on PATH; cmeel: glslang 13 in process and SPIRV-Tools 2023.5 (the toolchain extra); the summary line names the one that ran",
    )
    p.set_defaults(func=cmd_check_shaders)

    p = sub.add_parser("bench", parents=[common], help="benchmarks (noise)", description="Benchmarks; see benchmarks/README.md.")
    bsub = p.add_subparsers(dest="what", metavar="WHAT", required=True)
    b = bsub.add_parser(
        "noise",
        parents=[common],
        help="noise dispatch vs numpy reference and FMA peak",
        description="Median noise dispatch time, sub-samples/s, numpy reference ratio and FMA fraction.",
    )
    b.add_argument("--size", type=number(4, 65536, integer=True), default=128)
    b.add_argument("--cells", default="8")
    b.add_argument("--supersample", type=number(1, 8, integer=True), default=5)
    b.add_argument("--repeats", type=number(1, 1000, integer=True), default=5, help="dispatches to take the median of (default 5)")
    b.add_argument("--numpy-seconds", type=number(0, 3600), default=10.0, help="size the numpy baseline to take about this long (0: skip)")
    b.add_argument("--no-command", action="store_true", help="skip timing the whole `vkclouds noise` command")
    b.add_argument("--local-size", metavar="X,Y,Z", help="workgroup size of the noise shader (default 64,1,1)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=cmd_bench)
    b = bsub.add_parser(
        "render",
        parents=[common],
        help="frame times of the cloud scene vs a flat plane",
        description="Median frame times (GPU timestamps and wall) of the cloud scene and, interleaved in the "
        "same run, of the flat untessellated plane; pipeline statistics; the whole capture command.",
    )
    b.add_argument("--sizes", default="1280x720,1920x1080", help="WIDTHxHEIGHT list (default 1280x720,1920x1080)")
    b.add_argument("--msaa", default="1,4", help="sample counts (default 1,4)")
    b.add_argument(
        "--cameras",
        default="default,worst",
        help="any of default (the capture view), worst (grazing, across the sea), high (from 80 m, looking down), level (from 3 m, looking level)",
    )
    b.add_argument("--frames", type=number(1, 100000, integer=True), default=30, help="measured frames per configuration (default 30)")
    b.add_argument("--warmup", type=number(0, 10000, integer=True), default=5, help="frames before measuring (default 5)")
    b.add_argument("--no-command", action="store_true", help="skip timing the whole `vkclouds capture` command")
    b.add_argument("--preset", metavar="NAME|FILE", help="the scene to measure (default: the default preset)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=cmd_bench_render)
    b = bsub.add_parser(
        "check-shaders",
        parents=[common],
        help="check-shaders against a parallel glslangValidator loop",
        description="Whole `vkclouds check-shaders` runs on FOLDER (cold without and with the device, warm) "
        "against a parallel glslangValidator -V loop over the same files, interleaved; medians.",
    )
    b.add_argument("folder", help="a folder of shaders")
    b.add_argument("-j", "--jobs", type=number(1, 1024, integer=True), default=None, metavar="N", help="parallel jobs (default: all cores)")
    b.add_argument("--repeats", type=number(1, 100, integer=True), default=3)
    b.add_argument("--no-device", action="store_true", help="skip the runs with device checks")
    b.add_argument(
        "--toolchains",
        default="auto",
        metavar="LIST",
        help="the toolchains of the cold --no-device runs, comma-separated: auto (the default; the JSON says which it was), system, cmeel",
    )
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=cmd_bench_check_shaders)
    return ap


class Terminated(BaseException):
    """SIGTERM (or SIGHUP: the terminal went away), raised in the main thread so that every
    ``finally`` (temp files, ffmpeg, GPU objects) runs as for Ctrl-C; exit 128 + the signal."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.status = 128 + int(signum)
        self.word = "hung up" if signum == signal.SIGHUP else "terminated"


def _on_sigterm(signum, frame):
    raise Terminated(signum)


_STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


ERROR_CHARS = 600  # an error line quotes what it was given; a longer one is cut there


def _error_line(text: str) -> str:
    """One line however odd its input: control characters (a NUL, a newline) escaped, and cut to
    ERROR_CHARS characters (a --set value of 100,000 characters is not echoed whole)."""
    text = printable(str(text))
    if len(text) > ERROR_CHARS:
        text = f"{text[: ERROR_CHARS - 100]} ... ({len(text) - ERROR_CHARS + 100:,} characters left out)"
    return text


def _stderr(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (BrokenPipeError, OSError):
        pass


def main(argv=None) -> int:
    parser = build_parser()
    argv = join_negative_values(parser, list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        _stderr(_error_line(f"vkclouds: error: {exc}"))
        return exc.exit_status
    for name, default in (("verbose", False), ("validation", False), ("gpu", None), ("quiet", False)):
        if not hasattr(args, name):
            setattr(args, name, default)

    set_quiet(args.quiet)
    jobs.hold_signals_around_submissions()  # a signal lands between submissions, never inside one
    # force: each run of main (the tests call it in process) logs to the sys.stderr of that run
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="vkclouds: %(levelname)s: %(message)s", force=True)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _STOP_SIGNALS:
            if signal.getsignal(sig) != signal.SIG_IGN:  # nohup's SIGHUP stays ignored
                previous[sig] = signal.signal(sig, _on_sigterm)
    try:
        return args.func(args)
    except VkcloudsError as exc:
        _stderr(_error_line(f"vkclouds: error: {exc}"))
        return exc.exit_status
    except KeyboardInterrupt:
        _stderr("vkclouds: interrupted")
        return 130
    except Terminated as exc:
        _stderr(f"vkclouds: {exc.word}")
        return exc.status
    except BrokenPipeError:
        # the reader went away (`vkclouds ... | head`): not an error of ours; keep Python from
        # complaining again when it flushes stdout at exit
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # a bug: still one line, the traceback with -v
        if args.verbose:
            raise
        _stderr(_error_line(f"vkclouds: internal error: {type(exc).__name__}: {exc}") + " (run with -v for the traceback)")
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
