"""The jobs of `vkclouds capture`, `noise`, `devices` and `encode`, built on the Python API
(vkclouds/api.py): the device a command opens, the noise volume, stills, animations, their
shards, encoding a sequence, cube maps and panoramas. Files are written through
vkclouds.writers, atomically. The CLI maps its flags to these and imports no engine
(tests/unit/test_layers.py)."""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vkclouds import bake, hostmem, volume_bake
from vkclouds._version import __version__
from vkclouds.api import Renderer, aov_names, display_view, panorama_image, skybox_face
from vkclouds.config import Config
from vkclouds.display import resolve_view
from vkclouds.errors import ConfigError, OutputError, VkcloudsError
from vkclouds.exports import check_compress, check_target, encode_dds_cube, encode_ktx2_cube, parse_compress, sidecar_path, write_volume
from vkclouds.extras import need
from vkclouds.gpu import Context, list_devices
from vkclouds.gpu.commands import guard_submissions
from vkclouds.gpu.selection import ANY, RENDER, choose, noise_requirements
from vkclouds.noise_params import NoiseParams, to_float
from vkclouds.preview import KTX2_COMPRESSED_VOLUME, KTX2_UNCOMPRESSED_CUBE
from vkclouds.progress import progress
from vkclouds.scene.skybox import engine_faces
from vkclouds.worley.volume import generate
from vkclouds.writers import (
    ANIMATION_EXTENSIONS,
    AnimationWriter,
    atomic_group,
    check_sequence_pattern,
    check_writable,
    complete_image,
    is_hdr_path,
    is_sequence_pattern,
    noise_preview,
    read_image,
    regular_file_problem,
    sequence_frames,
    sequence_path,
    write_aov_exr,
    write_bytes,
    write_image,
)

log = logging.getLogger("vkclouds.jobs")


# ---------------------------------------------------------------- the signal policy of the jobs
try:  # the C module: `signal`'s enum wrapping costs 45 us a submission
    import _signal as _sig
except ImportError:  # pragma: no cover - another Python
    _sig = signal
_HELD = (int(signal.SIGINT), int(signal.SIGTERM), int(signal.SIGHUP))


@contextlib.contextmanager
def signals_held():
    """SIGINT, SIGTERM and SIGHUP held for the block: their Python handlers (which raise) run once it
    ends. The CLI runs every GPU submission inside it (gpu.commands.guard_submissions). (Blocking the signals in this thread would not do: another thread of the process, a
    driver's worker, can take a process-wide signal, and Python runs the handler here anyway.)"""
    if threading.current_thread() is not threading.main_thread():
        yield  # handlers run in the main thread only
        return
    caught: list = []
    previous = {}
    for sig in _HELD:
        previous[sig] = _sig.getsignal(sig)
        _sig.signal(sig, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            _sig.signal(sig, handler)
        for signum, frame in caught[:1]:
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


MAX_FRAMES = 100000  # frames in one animation


def hold_signals_around_submissions() -> None:
    """Every GPU submission of this process inside signals_held: a signal lands between
    submissions, never inside one (the CLI's policy, installed once at its start)."""
    guard_submissions(signals_held)


# ---------------------------------------------------------------- the device a command opens
# what each command needs of a device: `vkclouds devices` says which a device can run, and each
# command opens its context with its own (no command refuses a device for another's needs)
COMMANDS = {
    "capture": RENDER,
    "view": RENDER,
    "bench render": RENDER,
    "noise": noise_requirements("r16f"),
    "bench noise": noise_requirements("r8"),
    "check-shaders": ANY,
}


def open_context(validation: bool | None = None, gpu: str | None = None, *, noise_format: str | None = None, **kw) -> Context:
    """The Vulkan context of a command: one that renders, or with ``noise_format`` one that
    generates a noise volume of that texel format (vkclouds.gpu.selection says what each needs)."""
    return Context(validation=validation, gpu=gpu, requirements=noise_requirements(noise_format) if noise_format else RENDER, **kw)


def device_lines(wanted: str | None = None) -> tuple[list[str], bool]:
    """`vkclouds devices`: a line per Vulkan device (and the commands it can run, where usable),
    the one capture would pick marked (else the one check-shaders would); and whether any is usable."""
    reports = list_devices(ANY, COMMANDS)  # usable: any Vulkan 1.2 device with a graphics+compute queue
    chosen = None
    for command in ("capture", "check-shaders"):
        candidates = [replace(r, reasons=r.commands[command]) for r in reports]
        try:
            pick = choose(candidates, command, wanted)
        except VkcloudsError:
            continue
        chosen = reports[candidates.index(pick)]
        break
    lines = []
    for r in reports:
        lines.append(r.line() + ("  <- chosen" if r is chosen else ""))
        if r.usable:
            lines.append(f"    {r.commands_line()}")
    return lines, any(r.usable for r in reports)


def noise_volume(ctx, params: NoiseParams, *, use_cache: bool = True) -> tuple[np.ndarray, tuple, dict, bool]:
    """`vkclouds noise`: the volume of ``params`` (generated, or from the cache): its stored
    texels, channel means, timings (gpu_s, wall_s) and whether it came from the cache."""
    vol = generate(ctx, params, use_cache=use_cache)
    try:
        return vol.data, vol.means, vol.timings, vol.from_cache
    finally:
        vol.close()


def check_still_target(path: str) -> None:
    """OutputError before any GPU work unless ``path`` can take a still (an animation target gets
    a pointer to --frames/--duration)."""
    if is_sequence_pattern(path) or Path(path).suffix.lower() in ANIMATION_EXTENSIONS:
        raise ConfigError(f"{path} is an animation target: give --frames N or --duration SECONDS (a still is .png, .jpg, .webp or .tif)")
    check_writable(path, "still")


def still(ctx, cfg, path: str, *, use_cache: bool = True, aovs=()) -> None:
    """Render ``cfg`` once (vkclouds.api.Renderer) and write it to ``path`` (format from the
    extension: .exr and .hdr from an HDR render, linear and unclipped); with ``aovs``, the beauty
    and those render passes into one multi-layer EXR."""
    with Renderer(preset=cfg, ctx=ctx, use_cache=use_cache, hdr=is_hdr_path(path)) as r:
        out = r.render_config(r.cfg, aovs=aovs)
    if aovs:
        write_aov_exr(path, out.pop("beauty"), out)
    else:
        write_image(path, out[..., :3])


def check_animation(cfg, frames: int, fps: float) -> None:
    """ConfigError unless ``frames`` frames at ``fps`` from render.time are a valid animation."""
    if not 1 <= frames <= MAX_FRAMES:
        raise ConfigError(f"an animation needs 1 to {MAX_FRAMES} frames (--duration x --fps, or --frames), got {frames}")
    last = cfg.render.time + (frames - 1) / fps
    if not -1e6 <= last <= 1e6:
        raise ConfigError(f"the last frame's time {last:g} s is beyond render.time's range (-1e6 to 1e6)")


def animation_writer(cfg, path: str, frames: int, fps: float):
    """The writer for ``frames`` frames at ``fps`` into ``path``, every check done up front."""
    check_animation(cfg, frames, fps)
    return AnimationWriter(path, fps, frames, (cfg.render.width, cfg.render.height))


def animation(ctx, cfg, writer, frames: int, fps: float, *, use_cache: bool = True, indices=None) -> int:
    """Frames at t = render.time + i / fps into ``writer`` (GIF, video or image sequence), for i
    in ``indices`` (default: all), rendered by one vkclouds.api.Renderer; returns how many."""
    todo = list(range(frames) if indices is None else indices)
    if not todo:
        return 0
    hdr = writer.kind == "sequence" and is_hdr_path(writer.path)  # an .exr or .hdr sequence
    with Renderer(preset=cfg, ctx=ctx, use_cache=use_cache, hdr=hdr) as r, writer:
        for i in progress(todo, total=len(todo), desc="frames", unit="frame"):
            writer.add(r.render(time=cfg.render.time + i / fps)[..., :3], index=i)
    return len(todo)


def parse_shard(text: str | None, count: int | None = None, env=None) -> tuple[int, int] | None:
    """(index, count) from ``--shard I/N`` (0-based I), or, with ``--shard auto`` (or
    --shard-count), from a batch system: Slurm array jobs (SLURM_ARRAY_TASK_ID, less
    SLURM_ARRAY_TASK_MIN, of SLURM_ARRAY_TASK_COUNT) or Kubernetes Indexed Jobs
    (JOB_COMPLETION_INDEX, with ``count`` from --shard-count); None: no sharding. The batch
    system's variables alone never shard: a job that renders one animation a task is common."""
    env = os.environ if env is None else env
    if text is None and count is None:
        return None
    if text is not None and text.strip().lower() != "auto":
        try:
            i, n = (int(x) for x in text.split("/"))
        except ValueError:
            raise ConfigError(f"--shard wants I/N with 0 <= I < N, like 0/4, got {text!r}") from None
        where = "--shard"
    elif env.get("SLURM_ARRAY_TASK_ID") and env.get("SLURM_ARRAY_TASK_COUNT"):
        try:
            i = int(env["SLURM_ARRAY_TASK_ID"]) - int(env.get("SLURM_ARRAY_TASK_MIN", "0"))
            n = int(env["SLURM_ARRAY_TASK_COUNT"])
        except ValueError:
            raise ConfigError("SLURM_ARRAY_TASK_ID / _MIN / _COUNT are not integers") from None
        where = "the Slurm array (SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT)"
    elif env.get("JOB_COMPLETION_INDEX") is not None and env.get("JOB_COMPLETION_INDEX") != "":
        if count is None:
            raise ConfigError("JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job): give the job's completions as --shard-count N")
        try:
            i, n = int(env["JOB_COMPLETION_INDEX"]), int(count)
        except ValueError:
            raise ConfigError("JOB_COMPLETION_INDEX is not an integer") from None
        where = "the Indexed Job (JOB_COMPLETION_INDEX of --shard-count)"
    elif count is not None:
        raise ConfigError(
            "--shard-count N takes this task's index from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job), which is not set; give --shard I/N instead"
        )
    else:
        raise ConfigError(
            "--shard auto takes the share from a Slurm array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a "
            "Kubernetes Indexed Job (JOB_COMPLETION_INDEX with --shard-count), and neither is set"
        )
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"shard {i}/{n} from {where}: the index must be from 0 to count - 1 and the count at least 1")
    return i, n


def shard_frames(
    frames: int, shard: tuple[int, int] | None, pattern: str | None = None, size: tuple[int, int] | None = None
) -> tuple[list[int], int]:
    """The global frame numbers this shard renders (every N-th, from its index: shards take
    equal shares of any stretch of the animation) less those whose image is already complete at
    ``size`` (so a shard resumes); and how many were skipped. A frame's name that is a FIFO, a
    device or a folder is an OutputError (it would block or could never be replaced)."""
    mine = list(range(frames)) if shard is None else list(range(shard[0], frames, shard[1]))
    if pattern is None:
        return mine, 0
    todo = []
    for i in mine:
        path = sequence_path(pattern, i)
        what = regular_file_problem(path)
        if what is not None:
            raise OutputError(f"cannot write frame {i} to {path}: it is {what}; remove it or choose another pattern")
        if not complete_image(path, size):
            todo.append(i)
    return todo, len(mine) - len(todo)


def encode(pattern: str, output: str, fps: float, allow_gaps: bool = False) -> int:
    """Join the image sequence ``pattern`` (every frame from 0 to the highest number found) into a
    GIF or video at ``fps``; returns the frame count. A missing frame is a ConfigError naming it,
    unless ``allow_gaps`` (then the frames there are are joined in order)."""
    if not is_sequence_pattern(pattern):
        raise ConfigError(f"encode wants a sequence pattern with the frame number, like f_%04d.png, got {pattern!r}")
    check_sequence_pattern(pattern, writable=False)  # an input: its folder may be read-only
    numbers = sequence_frames(pattern)
    if not numbers:
        raise ConfigError(f"encode: no frames: {sequence_path(pattern, 0)} does not exist")
    missing = sorted(set(range(numbers[-1] + 1)) - set(numbers))
    if missing and not allow_gaps:
        names = ", ".join(sequence_path(pattern, i) for i in missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
        raise ConfigError(
            f"encode: {len(missing)} of frames 0..{numbers[-1]} missing ({names}): render them "
            f"(a sharded or resumed capture fills them in) or pass --allow-gaps"
        )
    paths = [sequence_path(pattern, i) for i in numbers]
    first = read_image(paths[0])
    writer = AnimationWriter(output, fps, len(paths), (first.shape[1], first.shape[0]))
    if writer.kind == "sequence":
        raise ConfigError(f"encode writes a .gif or a video, not another sequence: {output}")

    with writer:
        for i, path in enumerate(progress(paths, total=len(paths), desc="encoding", unit="frame")):
            img = first if i == 0 else read_image(path)
            if img.shape != first.shape:
                raise ConfigError(f"encode: {path} is {img.shape[1]}x{img.shape[0]}, {paths[0]} is {first.shape[1]}x{first.shape[0]}")
            writer.add(img)
    return len(paths)


# ---------------------------------------------------------------- skyboxes
def square(ctx, cfg, size: int):
    """``cfg`` at ``size`` x ``size`` (a skybox's faces), validated for the device."""
    return replace(cfg, render=replace(cfg.render, width=size, height=size)).validate(ctx.limits.maxImageDimension2D)


def cube_faces(renderer, time: float | None = None, convention: str = "vulkan") -> list[tuple[str, np.ndarray]]:
    """The six faces (vkclouds.api.Renderer.cube_faces) at ``time``, each (size, size, 3) uint8
    sRGB (float32 linear from an HDR Renderer), arranged as engine ``convention`` samples them."""
    faces = [img[..., :3] for img in renderer.cube_faces(time).values()]
    return list(zip(CUBE_NAMES, engine_faces(faces, convention), strict=True))


def panorama_animation(
    ctx, cfg, writer, frames: int, fps: float, width: int, *, use_cache: bool = True, indices=None, convention: str = "vulkan"
) -> int:
    """An animated equirectangular panorama: frames at t = render.time + i / fps into ``writer``,
    for i in ``indices`` (default: all; a shard's share of a sequence); returns how many."""
    todo = list(range(frames) if indices is None else indices)
    if not todo:
        return 0
    hdr = writer.kind == "sequence" and is_hdr_path(writer.path)
    view = None if hdr else display_view(cfg)
    # (rendered in linear light either way: an 8-bit panorama is filtered before it is encoded)
    with Renderer(preset=square(ctx, cfg, max(16, width // 4)), ctx=ctx, use_cache=use_cache, hdr=True) as r, writer:
        for i in progress(todo, total=len(todo), desc="frames", unit="frame"):
            faces = cube_faces(r, cfg.render.time + i / fps)
            writer.add(panorama_image([img for _, img in faces], width, convention, hdr=hdr, view=view), index=i)
    return len(todo)


CUBE_NAMES = ("px", "nx", "py", "ny", "pz", "nz")


def check_skybox_target(path: str, cubemap: bool, panorama: bool, frames: int | None = None) -> None:
    """Every check of a skybox's target before any GPU work; ``frames``: an animated cube map,
    one cube map a frame (six images each by a {face} pattern, or one .ktx2), the frame number
    in the name."""
    if cubemap and panorama:
        raise ConfigError("give either --cubemap or --panorama, not both")
    if panorama and "{face}" in path:
        raise ConfigError(f"a panorama is one image: {{face}} names a cube map's six (use --cubemap), got {path!r}")
    if frames is None and (is_sequence_pattern(path.replace("{face}", "px"))):
        raise ConfigError(f"{path!r} holds a frame number: an animated skybox takes --frames N or --duration SECONDS")
    if cubemap and frames is not None:
        ktx2 = Path(path).suffix.lower() in (".ktx2", ".dds")
        if "{face}" not in path and not ktx2:
            raise ConfigError(
                f"--cubemap writes a .ktx2 or .dds cube map or six images named by a {{face}} pattern like sky_{{face}}_%04d.png, got {path!r}"
            )
        rest = path.replace("{face}", "px")
        if not is_sequence_pattern(rest):
            raise ConfigError(
                f"an animated cube map is one cube map a frame: put the frame number in the name, like "
                f"sky_{{face}}_%04d.png or sky_%04d.ktx2, got {path!r}"
            )
        for name in CUBE_NAMES if "{face}" in path else ("",):
            check_sequence_pattern(path.replace("{face}", name), frames, None if ktx2 else "still")
        return
    if cubemap:
        if "{face}" in path:
            for name in CUBE_NAMES:
                check_writable(path.replace("{face}", name), "still")
        elif Path(path).suffix.lower() in (".ktx2", ".dds"):
            check_writable(path)
        else:
            raise ConfigError(
                f"--cubemap writes a .ktx2 or .dds cube map or six images named by a {{face}} pattern like sky_{{face}}.png, got {path!r}"
            )
    else:
        check_writable(path, "still")


def write_cube(path: str, faces, *, mips: bool = False, compress: tuple[str, ...] = ()) -> list[str]:
    """One cube map: six images by the {face} pattern of ``path``, or one KTX2 or DDS cube map
    (with ``mips``, its mip chain; ``compress``: bc7 blocks, KTX2's zstd)."""
    if "{face}" in path:
        written = []
        with atomic_group():  # all six faces or none (a full disk, SIGTERM)
            for name, img in faces:
                write_image(path.replace("{face}", name), img)
                written.append(path.replace("{face}", name))
        return written
    images = [img for _, img in faces]
    if Path(path).suffix.lower() == ".dds":
        write_bytes(path, encode_dds_cube(images, mips=mips, compress=compress))
    else:
        write_bytes(path, encode_ktx2_cube(images, f"vkclouds {__version__}", mips=mips, compress=compress))
    return [path]


def cube_animation(
    ctx,
    cfg,
    path: str,
    frames: int,
    fps: float,
    size: int,
    *,
    use_cache: bool = True,
    convention: str = "vulkan",
    mips: bool = False,
    compress: tuple[str, ...] = (),
    hdr: bool = False,
) -> int:
    """An animated cube map: for frame i (t = render.time + i / fps) the cube map at ``path``
    with the frame number filled in (six images or a KTX2 each); returns the files written."""
    written = 0
    with Renderer(preset=square(ctx, cfg, size), ctx=ctx, use_cache=use_cache, hdr=hdr or is_hdr_path(path)) as r:
        for i in progress(range(frames), total=frames, desc="cube maps", unit="frame"):
            faces = cube_faces(r, cfg.render.time + i / fps, convention)
            # the frame number first ({face} is no frame field), then the face
            target = path.replace("{face}", "\0FACE\0")
            target = sequence_path(target, i).replace("\0FACE\0", "{face}")
            written += len(write_cube(target, faces, mips=mips, compress=compress))
    return written


def skybox(
    ctx,
    cfg,
    path: str,
    *,
    cubemap: bool,
    size: int,
    use_cache: bool = True,
    convention: str = "vulkan",
    mips: bool = False,
    compress: tuple[str, ...] = (),
    hdr: bool = False,
) -> list[str]:
    """Write a cube map (``size`` per face) or an equirectangular panorama (``size`` wide) in an
    engine's ``convention``; .exr and .hdr from an HDR render. The files written."""
    face = skybox_face("cube" if cubemap else "panorama", size)
    hdr = hdr or is_hdr_path(path)
    # (a panorama is rendered in linear light either way: filtered first, encoded after)
    with Renderer(preset=square(ctx, cfg, face), ctx=ctx, use_cache=use_cache, hdr=hdr or not cubemap) as r:
        faces = cube_faces(r, convention=convention if cubemap else "vulkan")
    if cubemap:
        return write_cube(path, faces, mips=mips, compress=compress)
    view = None if hdr else display_view(cfg)
    write_image(path, panorama_image([img for _, img in faces], size, convention, hdr=hdr, view=view))
    return [path]


# ---------------------------------------------------------------- `vkclouds capture` as one request
# the batch schedulers whose array index an animation could shard by (--shard auto)
BATCH_VARIABLES = ("SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX")


@dataclass(frozen=True)
class CaptureRequest:
    """One capture: a still (or its render passes, ``aovs``), an animation (``frames`` or
    ``duration`` at ``fps``, sharded by ``shard``/``shard_count``), a cube map or a panorama
    (``cubemap``, ``panorama``; animated too), of ``cfg`` into ``output``. ``validate()`` checks
    every combination before any GPU work; ``run()`` renders and writes, and returns the line
    that says what was written. The CLI maps its flags to one; a Python caller builds the same."""

    cfg: Config
    output: str
    cubemap: bool = False
    panorama: bool = False
    frames: int | None = None
    duration: float | None = None
    fps: float = 30.0
    shard: str | None = None
    shard_count: int | None = None
    compress: str | None = None
    mips: bool = False
    hdr: bool = False
    convention: str = "vulkan"
    aov: str | None = None
    use_cache: bool = True

    @property
    def animated(self) -> bool:
        return self.duration is not None or self.frames is not None

    @property
    def kind(self) -> str:
        """ "aov", "still", "animation", "cube", "cube animation", "panorama" or "panorama animation"."""
        if self.aov is not None:
            return "aov"
        if self.panorama and not self.cubemap:
            return "panorama animation" if self.animated else "panorama"
        if self.cubemap:
            return "cube animation" if self.animated and self.shard is None else "cube"
        return "animation" if self.animated else "still"

    def frame_count(self) -> int:
        """The frames of an animation: ``frames``, or ``duration`` at ``fps`` (not both)."""
        if self.duration is not None and self.frames is not None:
            raise ConfigError("give either --duration or --frames, not both")
        return self.frames if self.frames is not None else int(round(self.duration * self.fps))

    @property
    def compression(self) -> tuple[str, ...]:
        return parse_compress(self.compress)

    @property
    def aovs(self) -> tuple[str, ...]:
        return aov_names(self.aov) if self.aov is not None else ()

    def validate(self) -> CaptureRequest:
        """ConfigError (one line) for a combination that cannot be written, before any GPU
        work: a view or OpenColorIO config, the memory a skybox needs, the cube-map-only flags,
        --convention, --aov, the target of each kind."""
        cfg = self.cfg
        resolve_view(cfg.render.view, cfg.render.display, cfg.render.ocio_config)  # a bad view or config: said before any work
        if self.panorama or self.cubemap:
            skybox_face("cube" if self.cubemap else "panorama", cfg.render.width, "--width")
        if self.cubemap or self.panorama:
            self._check_memory()
        self._check_cube_flags()
        if self.convention != "vulkan" and not (self.cubemap or self.panorama):
            raise ConfigError(f"--convention {self.convention} arranges a skybox: give --cubemap or --panorama")
        if self.aov is not None:
            self._check_aovs()
        return self

    def _check_memory(self) -> None:
        w = self.cfg.render.width
        if self.panorama and not self.cubemap:
            hostmem.check_fits(hostmem.panorama_bytes(w), f"a {w}x{w // 2} panorama", "give a smaller --width")
        else:
            hostmem.check_fits(hostmem.cube_bytes(w), f"a cube map of 6 faces of {w}x{w}", "give a smaller --width")

    def _check_cube_flags(self) -> None:
        compress = self.compression
        flag = "--compress" if compress else "--mips" if self.mips else "--hdr"
        if not (compress or self.mips or self.hdr):
            return
        if not self.cubemap:
            # the hint fits the flag: only --hdr has an answer outside cube maps (an HDR file format)
            hint = {
                "--hdr": "stills and panoramas are HDR as .exr or .hdr",
                "--mips": "a still or a panorama is one image of one level",
                "--compress": "stills and panoramas are written uncompressed (.png, .exr ...)",
            }[flag]
            raise ConfigError(f"{flag} applies to cube maps: give --cubemap -o sky.ktx2 or sky.dds ({hint})")
        ext = os.path.splitext(self.output)[1].lower()
        if "{face}" in self.output or ext not in (".ktx2", ".dds"):
            raise ConfigError(f"{flag} goes into one .ktx2 or .dds cube map, not {self.output!r} (six .exr faces are HDR already)")
        check_compress(self.output, ext, compress, "hdr" if self.hdr else None)

    def _check_aovs(self) -> None:
        if not self.aovs:
            raise ConfigError("--aov wants a list of render passes: depth,normal,mask (any of them)")
        if self.cubemap or self.panorama or self.animated:
            raise ConfigError("--aov writes the render passes of a still: no --cubemap, --panorama, --frames or --duration")
        if not self.output.lower().endswith(".exr"):
            raise ConfigError(f"--aov writes one multi-layer OpenEXR: give -o NAME.exr, got {self.output!r}")

    def run(self, context, note=None) -> str:
        """Render and write (``context``: makes the Vulkan context, a context manager; ``note``:
        takes a line for the user, such as a batch scheduler's index that nothing shards by);
        the line that says what was written."""
        self.validate()
        t0 = time.perf_counter()
        kind = self.kind
        if kind == "panorama animation":
            return self._panorama_animation(context, note, t0)
        if kind == "cube animation":
            line = self._cube_animation(context, t0)
            self._three_note(note)
            return line
        if kind in ("cube", "panorama"):
            line = self._skybox(context, t0)
            self._three_note(note)
            return line
        if kind == "animation":
            return self._animation(context, note, t0)
        if self.shard is not None:
            raise ConfigError("--shard splits an animation: give --frames N or --duration SECONDS and an image sequence pattern")
        return self._still(context, t0)

    def _three_note(self, note) -> None:
        """Once a KTX2 cube map is written: what three.js's KTX2Loader makes of an uncompressed one."""
        if note is not None and self.cubemap and self.output.lower().endswith(".ktx2") and "bc7" not in self.compression:
            note(f"vkclouds: note: {KTX2_UNCOMPRESSED_CUBE}")

    def _shard_of(self, writer, frames: int, size: tuple[int, int], note):
        """(shard, frames to render, frames skipped as complete) of an animation into ``writer``:
        the share shard or shard_count names (only an image sequence shards), less the frames a
        sequence already has whole."""
        shard = parse_shard(self.shard, self.shard_count)
        if shard is not None and writer.kind != "sequence":
            raise ConfigError(
                f"a sharded render writes an image sequence (like f_%04d.png), not {writer.kind}; join the frames with vkclouds encode afterwards"
            )
        if shard is None and writer.kind == "sequence" and note is not None:
            batch = [v for v in BATCH_VARIABLES if os.environ.get(v, "") != ""]
            if batch:
                note(
                    f"vkclouds: note: {batch[0]} is set but nothing shards this render: every frame is rendered here "
                    f"(give --shard auto to render this task's share)"
                )
        todo, skipped = shard_frames(frames, shard, self.output if writer.kind == "sequence" else None, size)
        return shard, todo, skipped

    @staticmethod
    def _share(shard, done: int, skipped: int) -> str:
        share = f", shard {shard[0]}/{shard[1]}" if shard else ""
        return share + (f": rendered {done}, {skipped} already complete" if shard or skipped else "")

    def _panorama_animation(self, context, note, t0: float) -> str:
        cfg, frames = self.cfg, self.frame_count()
        w = cfg.render.width
        anim = replace(cfg, render=replace(cfg.render, height=max(1, w // 2)))
        writer = animation_writer(anim, self.output, frames, self.fps)
        shard, todo, skipped = self._shard_of(writer, frames, (w, max(1, w // 2)), note)
        with context() as ctx:
            done = panorama_animation(ctx, cfg, writer, frames, self.fps, w, use_cache=self.use_cache, indices=todo, convention=self.convention)
        share = self._share(shard, done, skipped)
        return f"{self.output}: {frames} panorama frames of {w}x{w // 2} at {self.fps:g} fps ({writer.kind}){share}, {time.perf_counter() - t0:.2f} s"

    def _cube_animation(self, context, t0: float) -> str:
        cfg, frames = self.cfg, self.frame_count()
        check_animation(cfg, frames, self.fps)
        check_skybox_target(self.output, True, self.panorama, frames)
        size = cfg.render.width
        with context() as ctx:
            n = cube_animation(
                ctx,
                cfg,
                self.output,
                frames,
                self.fps,
                size,
                use_cache=self.use_cache,
                convention=self.convention,
                mips=self.mips,
                compress=self.compression,
                hdr=self.hdr,
            )
        return (
            f"{self.output}: {frames} cube maps of 6 faces of {size}x{size} at {self.fps:g} fps, t = {cfg.render.time:g} .. "
            f"{cfg.render.time + (frames - 1) / self.fps:g} s, {time.perf_counter() - t0:.2f} s ({n} file(s))"
        )

    def _skybox(self, context, t0: float) -> str:
        cfg = self.cfg
        if self.shard is not None:
            raise ConfigError("--shard does not apply to skyboxes")
        check_skybox_target(self.output, self.cubemap, self.panorama)
        with context() as ctx:
            written = skybox(
                ctx,
                cfg,
                self.output,
                cubemap=self.cubemap,
                size=cfg.render.width,
                use_cache=self.use_cache,
                convention=self.convention,
                mips=self.mips,
                compress=self.compression,
                hdr=self.hdr,
            )
        w = cfg.render.width
        what = f"cube map, 6 faces of {w}x{w}" if self.cubemap else f"equirectangular panorama {w}x{w // 2}"
        return f"{self.output}: {what}, t = {cfg.render.time:g} s, {time.perf_counter() - t0:.2f} s ({len(written)} file(s))"

    def _animation(self, context, note, t0: float) -> str:
        cfg, frames = self.cfg, self.frame_count()
        writer = animation_writer(cfg, self.output, frames, self.fps)  # checks the target before any GPU work
        shard, todo, skipped = self._shard_of(writer, frames, (cfg.render.width, cfg.render.height), note)
        with context() as ctx:
            done = animation(ctx, cfg, writer, frames, self.fps, use_cache=self.use_cache, indices=todo)
        r = cfg.render
        return (
            f"{self.output}: {frames} frames at {self.fps:g} fps ({writer.kind}){self._share(shard, done, skipped)}, {r.width}x{r.height}, "
            f"{r.msaa}x MSAA, t = {r.time:g} .. {r.time + (frames - 1) / self.fps:g} s, {time.perf_counter() - t0:.2f} s"
        )

    def _still(self, context, t0: float) -> str:
        cfg, aovs = self.cfg, self.aovs
        check_still_target(self.output)
        with context() as ctx:
            still(ctx, cfg, self.output, use_cache=self.use_cache, aovs=aovs)
        r = cfg.render
        view = resolve_view(r.view, r.display, r.ocio_config)
        passes = f" with {', '.join(aovs)}" if aovs else ""
        shown = f", view {view.label}" if view is not None and not is_hdr_path(self.output) else ""
        return f"{self.output}: {r.width}x{r.height}, {r.msaa}x MSAA{passes}{shown}, t = {r.time:g} s, {time.perf_counter() - t0:.2f} s"


# ---------------------------------------------------------------- `vkclouds noise`, `encode`, `bake-mesh` as requests
@dataclass(frozen=True)
class NoiseRequest:
    """One noise volume of ``params`` into ``output`` (its container from the suffix: .npy,
    .ktx2, .dds, a slice atlas, raw), with ``mips``, as float32 (``as_float``, .npy), compressed
    (``compress``) and a ``preview`` picture beside it. ``validate()`` before any GPU work;
    ``run()`` generates (or takes the cache's), writes them together, and returns the lines
    that say what was written."""

    params: NoiseParams
    output: str
    mips: bool = False
    as_float: bool = False
    compress: str | None = None
    preview: str | None = None
    use_cache: bool = True
    voxel: float | None = None  # a .vdb's voxel size (m; default 1 / size)

    def validate(self) -> NoiseRequest:
        params = self.params.validate()
        if self.voxel is not None:
            if not self.output.lower().endswith(".vdb"):
                raise ConfigError("--voxel sets a .vdb's voxel size: give an output ending in .vdb, or leave --voxel out")
            if not (math.isfinite(self.voxel) and self.voxel > 0):
                raise ConfigError(f"--voxel must be a positive size in metres, got {self.voxel:g}")
        check_target(self.output, self.mips, parse_compress(self.compress), params.stored)
        texel = params.channels * (4 if self.as_float else params.dtype(0).itemsize)
        hostmem.check_fits(
            hostmem.volume_bytes(params.size, max(texel, 1), self.mips or self.output.lower().endswith((".png", ".exr", ".vdb"))),
            f"a {params.size}^3 volume export",
            "give a smaller --size (or leave out --mips)",
        )
        if self.as_float and not self.output.lower().endswith(".npy"):
            raise ConfigError("--float applies to .npy; for float texels in other containers use --format r32f or rgba32f")
        if self.preview:
            check_writable(self.preview, "still")
            same = {os.path.realpath(self.output), os.path.realpath(sidecar_path(self.output))}
            if os.path.realpath(self.preview) in same:
                raise ConfigError(f"--preview {self.preview} is the volume's own file ({self.output} or its sidecar): give the preview another name")
        return self

    def run(self, context, note=None) -> list[str]:
        """``context``: makes the Vulkan context (a context manager) for a volume of the format
        it is given: ``context(params.stored)``; ``note`` takes a line for the user (stderr)."""
        self.validate()
        params = self.params
        t0 = time.perf_counter()
        with context(params.stored) as ctx:
            data, means, timings, from_cache = noise_volume(ctx, params, use_cache=self.use_cache)
        with atomic_group():  # the volume, its sidecar and the preview land together or not at all
            notes = write_volume(
                self.output, data, params, means, mips=self.mips, as_float=self.as_float, compress=parse_compress(self.compress), voxel=self.voxel
            )
            if self.preview:
                write_image(self.preview, noise_preview(to_float(data)))
        total = time.perf_counter() - t0
        n, s = params.size, params.supersample
        how = "from the cache" if from_cache else f"generated in {timings['gpu_s'] * 1e3:.1f} ms GPU ({timings['wall_s'] * 1e3:.1f} ms wall)"
        lines = [
            f"{self.output}: {n}x{n}x{n} {params.stored}{' as float32' if self.as_float else ''}, "
            f"cells {','.join(map(str, params.cells))}, {s}^3 = {s**3} sub-samples a voxel ({params.subsamples:,} in all), "
            f"{how}, {total:.2f} s total; channel means {', '.join(f'{m:.4f}' for m in means)}",
            *(f"  {line}" for line in notes),
        ]
        if self.preview:
            lines.append(f"{self.preview}: preview of {4} z-slices per channel and a 2x2 tiling check")
        if note is not None and self.output.lower().endswith(".ktx2") and set(parse_compress(self.compress)) & {"bc4", "bc7"}:
            note(f"vkclouds: note: {KTX2_COMPRESSED_VOLUME}")
        return lines


@dataclass(frozen=True)
class EncodeRequest:
    """An image sequence ``pattern`` encoded into the video or GIF ``output`` at ``fps``."""

    pattern: str
    output: str
    fps: float = 30.0
    allow_gaps: bool = False

    def run(self) -> str:
        t0 = time.perf_counter()
        frames = encode(self.pattern, self.output, self.fps, allow_gaps=self.allow_gaps)
        return f"{self.output}: {frames} frames of {self.pattern} at {self.fps:g} fps, {time.perf_counter() - t0:.2f} s"


@dataclass(frozen=True)
class VolumeBakeRequest:
    """`vkclouds bake-volume`: the cloud sea of ``cfg`` at ``time`` in the box ``lo``..``hi``
    (world metres, y up) as a fog volume of ``voxel`` m voxels, written to ``output`` (.vdb, in
    a y-up or z-up world, or .npy)."""

    cfg: Config
    output: str
    lo: tuple
    hi: tuple
    voxel: float
    time: float = 0.0
    up: str = "y"
    use_cache: bool = True

    def validate(self) -> volume_bake.Region:
        if self.up not in ("y", "z"):
            raise ConfigError(f"--up must be y or z, got {self.up!r}")
        region = volume_bake.check_region(self.lo, self.hi, self.voxel)
        volume_bake.check_output(self.output)
        return region

    def run(self, context) -> str:
        region = self.validate()
        t0 = time.perf_counter()
        cfg = replace(self.cfg, render=replace(self.cfg.render, time=float(self.time)))
        ctx = context()
        try:
            heights = volume_bake.surface_heights(cfg, region, ctx=ctx, use_cache=self.use_cache)
        finally:
            ctx.close()
        density = volume_bake.fog_density(heights, region, cfg.fog.band)
        what = volume_bake.write_baked_volume(self.output, density, region, cfg, self.up)
        nx, ny, nz = region.shape
        return (
            f"{self.output}: {nx} x {ny} x {nz} voxels of {region.voxel:g} m, {what}; the surface from {heights.min():.2f} to "
            f"{heights.max():.2f} m, {float((density > 0).mean()) * 100:.1f}% of the box in cloud, t = {self.time:g} s, "
            f"{time.perf_counter() - t0:.2f} s"
        )


@dataclass(frozen=True)
class BakeRequest:
    """`vkclouds bake-mesh`: the mesh file ``mesh`` (scaled by ``scale``, split to edges of at
    most ``edge`` m) displaced by the clouds of ``cfg`` at ``frames`` times from ``time`` at
    ``fps`` (its share ``displacement`` of the sea's), written as glTF to ``output`` (one file
    with morph targets, or a numbered ``sequence``)."""

    cfg: Config
    mesh: str
    output: str
    frames: int = 1
    time: float = 0.0
    fps: float = 30.0
    scale: tuple = (1.0, 1.0, 1.0)
    edge: float | None = None
    displacement: float = 1.0
    sequence: bool = False
    use_cache: bool = True

    def validate(self) -> BakeRequest:
        if self.frames < 1:
            raise ConfigError(f"--frames must be at least 1, got {self.frames}")
        if self.sequence and self.frames < 2:
            raise ConfigError("--sequence numbers one file a frame: give --frames 2 or more")
        bake.output_names(self.output, self.sequence, self.frames)  # the path and the pattern, before any work
        need("pygltflib", "bake-mesh")
        return self

    def run(self, context) -> str:
        """``context``: makes the Vulkan context (closed here once the bake is done)."""
        self.validate()
        t0 = time.perf_counter()
        prepared = bake.prepare(bake.source_mesh(self.mesh, self.scale), self.edge)
        bake.check_bake_size(prepared, self.frames, self.sequence)
        times = [self.time + k / self.fps for k in range(self.frames)]
        ctx = context()
        try:
            baked = bake.bake(prepared, self.cfg, times, share=self.displacement, ctx=ctx, use_cache=self.use_cache)
        finally:
            ctx.close()
        names = bake.write_baked(baked, self.output, sequence=self.sequence)
        what = f"{len(baked.faces):,} triangles, {len(baked.positions[0]):,} vertices, edges up to {baked.edge:.3g} m"
        frames = f", {self.frames} frames" + (" as morph targets" if not self.sequence and self.frames > 1 else "") if self.frames > 1 else ""
        shut = "watertight" if baked.watertight else "not watertight (as its input)"
        first = names[0] if len(names) == 1 else names[0] + " .. " + names[-1]
        return f"{first}: {what}, {shut}{frames}, t = {self.time:g} s, {time.perf_counter() - t0:.2f} s"
