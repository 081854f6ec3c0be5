"""Every file vkclouds writes goes through here. Targets are checked before any GPU work (the
extension names the format; ``-``, folders, non-regular files such as device nodes and FIFOs,
names the filesystem cannot hold are refused), and writes are atomic: a temp file in the
target's folder, fsync, rename. A failure or SIGTERM/SIGINT removes the temp file; temp files
left by a killed process are swept from the folder once they are an hour old. Noise exports
(.npy, slice previews), stills (PNG, JPEG, WebP, TIFF through Pillow) and animations (GIF
through Pillow; H.264/VP9 video through the ffmpeg that imageio-ffmpeg ships) live here."""

from __future__ import annotations

import contextlib
import contextvars
import errno
import logging
import os
import re
import secrets
import stat
import string
import struct
import subprocess
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np
import png
from PIL import Image

from vkclouds._version import __version__
from vkclouds.colour import srgb_to_linear
from vkclouds.errors import OutputError
from vkclouds.extras import need

log = logging.getLogger("vkclouds.writers")

STILL_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP", ".tif": "TIFF", ".tiff": "TIFF", ".exr": "EXR", ".hdr": "HDR"}
HDR_FORMATS = ("EXR", "HDR")  # stills rendered to a float target: linear light, unclipped
VIDEO_EXTENSIONS = (".mp4", ".webm", ".mkv", ".mov")
ANIMATION_EXTENSIONS = (".gif", *VIDEO_EXTENSIONS)
NOISE_EXTENSIONS = (".npy", ".ktx2", ".dds", ".png", ".exr", ".raw", ".vdb")  # vkclouds/exports.py NOISE_CONTAINERS
KIND_EXTENSIONS = {"still": tuple(STILL_FORMATS), "animation": ANIMATION_EXTENSIONS, "noise": NOISE_EXTENSIONS}
KIND_WORDS = {"still": "an image", "animation": "an animation", "noise": "a noise volume"}

# .NAME.XXXXXXXX.vkclouds-tmp: ours alone; (.NAME.XXXXXXXX.tmp[.ext] is what earlier versions left)
TEMP_SUFFIX = ".vkclouds-tmp"
_TEMP_RE = re.compile(r"^\..*\.[A-Za-z0-9_]{8}\.vkclouds-tmp$")  # ours alone: other programs' temp files are theirs
STALE_AFTER_S = 3600.0
_swept: set[str] = set()
_FILE_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def _not_regular(mode: int) -> str | None:
    for test, word in _FILE_KINDS:
        if test(mode):
            return word
    return None if stat.S_ISREG(mode) else "not a regular file"


def _name_max(folder: Path) -> tuple[int, int]:
    try:
        return os.pathconf(folder, "PC_NAME_MAX"), os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):
        return 255, 4096


def check_writable(path: str | os.PathLike, kind: str | None = None) -> Path:
    """The path that will be written for ``path`` (symlinks followed, so a link keeps pointing at
    the new file), or OutputError before any GPU work: ``-``, a wrong extension for ``kind``
    ('still', 'animation', 'noise'), a folder, a device node, FIFO or socket, a missing or
    unwritable folder, a name too long for the filesystem."""
    text = os.fspath(path)
    if text in ("-", ""):
        raise OutputError(
            f"cannot write to {'standard output' if text == '-' else 'an empty path'}: give a file name like "
            f"{'clouds.png' if kind != 'noise' else 'worley.npy'}"
        )
    target = Path(os.path.realpath(text)) if os.path.islink(text) else Path(text)
    folder = target.parent if str(target.parent) else Path(".")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise OutputError(f"cannot write {text}: the file name is too long for the filesystem") from None
        raise OutputError(f"cannot write {text}: {exc.strerror or exc}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"cannot write {text}: it is a directory")
        what = _not_regular(st.st_mode)
        if what:
            raise OutputError(f"cannot write {text}: it is {what}, not a regular file (vkclouds never replaces one)")
        if target != Path(text) and target.suffix.lower() != Path(text).suffix.lower():
            # written through, as documented; but not over a file of another container
            raise OutputError(
                f"cannot write {text}: it links to {target}, and {Path(text).suffix or 'this'} data would replace that {target.suffix or 'file'}"
            )
    if kind is not None:
        ext = Path(text).suffix.lower()
        allowed = KIND_EXTENSIONS[kind]
        if ext not in allowed:
            extra = " or a pattern like clouds_%04d.png" if kind == "animation" else ""
            got = f"'{ext}' is not a format vkclouds writes" if ext else "the name has no extension to tell the format"
            raise OutputError(f"cannot write {KIND_WORDS[kind]} to {text}: {got}; use {', '.join(allowed)}{extra}")
    if not folder.is_dir():
        raise OutputError(f"cannot write {text}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"cannot write {text}: folder {folder} is not writable")
    name_max, path_max = _name_max(folder)
    if len(os.fsencode(target.name)) > name_max or len(os.fsencode(os.path.abspath(target))) >= path_max:
        raise OutputError(f"cannot write {text}: the file name is too long for the filesystem ({name_max} bytes at most)")
    return target


def sweep_stale_temps(folder: str | os.PathLike, max_age_s: float = STALE_AFTER_S) -> int:
    """Remove temp files of ours (``.NAME.XXXXXXXX.vkclouds-tmp``) older than ``max_age_s`` from
    ``folder``: what a killed process (SIGKILL, power loss) left. Once per folder per process."""
    key = os.path.abspath(folder)
    if key in _swept:
        return 0
    _swept.add(key)
    removed = 0
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for e in entries:
        if not _TEMP_RE.match(e.name):
            continue
        try:
            st = e.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > max_age_s and st.st_uid == os.getuid():
                os.unlink(e.path)
                removed += 1
        except OSError:
            continue
    if removed:
        log.info("removed %d stale temp file(s) from %s", removed, folder)
    return removed


def _temp_in(folder: Path, name: str) -> Path:
    """A new, empty temp file beside the target, with the usual mode (mkstemp-like, O_EXCL)."""
    stem = name[:80]
    umask = os.umask(0)
    os.umask(umask)
    for _ in range(100):
        tmp = folder / f".{stem}.{secrets.token_hex(4)}{TEMP_SUFFIX}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~umask)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise OSError(errno.EEXIST, "no free temp file name")


_GROUP: contextvars.ContextVar[list | None] = contextvars.ContextVar("vkclouds_atomic_group", default=None)


def _checked_for_replace(tmp: Path, target: Path, path) -> None:
    """Before a rename over ``target``: refuse a non-regular file there (something may have
    appeared while we rendered), and give the temp file the mode of the file it replaces (a
    0444 one stays read-only)."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return
    what = _not_regular(st.st_mode)
    if what:
        raise OutputError(f"cannot write {path}: it is {what}, not a regular file (vkclouds never replaces one)")
    os.chmod(tmp, stat.S_IMODE(st.st_mode))


def _write_error(exc, path, tmp, folder: Path) -> OutputError:
    # (OpenEXR raises RuntimeError for a failed write, with the OS's reason in its words)
    text = str(exc.strerror or exc) if isinstance(exc, OSError) else str(exc)
    first = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
    if (getattr(exc, "errno", None) is None or isinstance(exc, RuntimeError)) and _disk_full(folder):
        # numpy's short write says only "N requested and M written"; OpenEXR names the temp file
        first = "No space left on device" if "No space left" in first else f"No space left on device ({first})"
    elif isinstance(exc, RuntimeError) and tmp is not None:
        first = first.replace(str(tmp), str(path))
    return OutputError(f"cannot write {path}: {first}")


@contextlib.contextmanager
def atomic_group():
    """Files written inside the block (through atomic_path: every writer here) are renamed over
    their targets together once the block succeeds, and all removed if anything in it fails: an
    atlas and its sidecar, a cube map's six faces, a volume and its preview are all there or
    none is."""
    if _GROUP.get() is not None:  # nested: the outer group decides
        yield
        return
    pending: list = []  # (tmp, target, path) in the order written
    token = _GROUP.set(pending)
    try:
        yield
        current = None
        try:
            for tmp, target, path in pending:
                current = (tmp, path, target.parent)
                _checked_for_replace(tmp, target, path)
            for tmp, target, path in pending:
                current = (tmp, path, target.parent)
                os.replace(tmp, target)
        except (OSError, RuntimeError) as exc:
            raise _write_error(exc, current[1], current[0], current[2]) from None
        for folder in dict.fromkeys(target.parent for _, target, _ in pending):
            _fsync_folder(folder)
    finally:
        _GROUP.reset(token)
        for tmp, _, _ in pending:
            with contextlib.suppress(OSError):
                if os.path.lexists(tmp):
                    os.unlink(tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, kind: str | None = None):
    """Yield a temp path beside ``path``; on success it is fsynced and renamed over ``path``
    (inside an atomic_group: once the whole group has succeeded), on any failure (or
    SIGTERM/SIGINT, which the CLI turns into exceptions) removed."""
    target = check_writable(path, kind)
    folder = target.parent if str(target.parent) else Path(".")
    sweep_stale_temps(folder)
    try:
        tmp = _temp_in(folder, target.name)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    group = _GROUP.get()
    handed = False
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        if group is not None:
            if any(t == target for _, t, _ in group):
                raise OutputError(f"cannot write {path} twice in one output (two of its files have the same name)")
            group.append((tmp, target, path))
            handed = True
            return
        _checked_for_replace(tmp, target, path)
        os.replace(tmp, target)
        _fsync_folder(folder)  # the rename itself survives a power cut
    except (OSError, RuntimeError) as exc:
        raise _write_error(exc, path, tmp, folder) from None
    finally:
        if not handed:
            with contextlib.suppress(OSError):
                if os.path.lexists(tmp):
                    os.unlink(tmp)


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def _quiet_c_stderr():
    """C libraries' own error lines (libtiff's "TIFFAppendToStrip: Write error ...") held back
    while one file is encoded: the failure they describe becomes our one line instead; what they
    said is logged at debug level."""
    try:
        sink = tempfile.TemporaryFile()
    except OSError:
        yield
        return
    try:
        saved = os.dup(2)
    except OSError:
        sink.close()
        yield
        return
    try:
        os.dup2(sink.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        with contextlib.suppress(OSError):
            sink.seek(0)
            said = sink.read().decode("utf-8", "replace").strip()
            if said:
                log.debug("while writing: %s", said)
        sink.close()


def _disk_full(folder: Path) -> bool:
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < (1 << 20)


def write_bytes(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_npy(path, array: np.ndarray) -> None:
    with atomic_path(path, "noise") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array))


def write_png16(path, arr: np.ndarray) -> None:
    """uint16 [H, W, 3 or 4] as a 16-bit RGB(A) PNG, with pypng (Pillow writes 16-bit grey only).
    zlib level 1: on a 128^3 RGBA atlas level 6 took 4 s for a file 0.2 % smaller."""
    h, w, c = arr.shape
    rows = np.ascontiguousarray(arr, ">u2").reshape(h, w * c)  # PNG samples are big-endian
    writer = png.Writer(w, h, greyscale=False, alpha=c == 4, bitdepth=16, compression=1)
    with atomic_path(path, "still") as tmp, open(tmp, "wb") as f:
        writer.write_packed(f, (row.tobytes() for row in rows))


def is_hdr_path(path) -> bool:
    """Whether ``path`` (a file, a sequence pattern or a {face} pattern) names an HDR format:
    .exr or .hdr, which take linear float pixels from an HDR render."""
    return STILL_FORMATS.get(Path(os.fspath(path)).suffix.lower()) in HDR_FORMATS


def write_image(path, rgb: np.ndarray) -> None:
    """Write uint8 [H, W] (grey), [H, W, 3] or [H, W, 4] (or uint16: 16-bit grey PNG/TIFF, 16-bit
    RGB(A) PNG) in the format the extension names (.png, .jpg/.jpeg, .webp, .tif/.tiff), with
    Pillow (16-bit colour PNG with pypng); float [H, W, 3 or 4] linear light (an HDR render) to
    .exr (half float) or .hdr (Radiance RGBE), unclipped."""
    arr = np.ascontiguousarray(rgb)
    fmt = STILL_FORMATS.get(Path(os.fspath(path)).suffix.lower())
    if arr.dtype.kind == "f":
        if fmt not in HDR_FORMATS:
            raise OutputError(f"cannot write {path}: linear float pixels (an HDR render) go to .exr or .hdr")
        lin = arr[..., :3] if arr.ndim == 3 else arr
        write_exr(path, lin) if fmt == "EXR" else write_radiance(path, lin)
        return
    if fmt == "HDR":
        raise OutputError(f"cannot write {path}: a Radiance .hdr holds an HDR render; this job makes 8-bit pictures (use .exr or .png)")
    if arr.dtype == np.uint16 and arr.ndim == 3 and arr.shape[2] in (3, 4) and fmt == "PNG":
        write_png16(path, arr)
        return
    sixteen = arr.dtype == np.uint16 and arr.ndim == 2 and fmt in ("PNG", "TIFF")  # 16-bit grey (noise atlases)
    if arr.dtype != np.uint8 and not sixteen:
        raise OutputError(f"cannot write {path}: images are written from uint8 pixels (or 16-bit PNG/TIFF), got {arr.dtype}")
    if fmt is None:
        check_writable(path, "still")  # raises the one-line error naming the formats
    if fmt == "EXR":  # half-float, linear light (the sRGB pixels decoded)
        rgb = arr[..., :3] if arr.ndim == 3 else arr
        lin = srgb_to_linear(rgb.astype(np.float32) / (65535.0 if rgb.dtype == np.uint16 else 255.0), np.float32)
        write_exr(path, lin)
        return
    img = Image.fromarray(arr)
    if fmt == "JPEG" and img.mode == "RGBA":
        img = img.convert("RGB")
    options = {"PNG": {}, "JPEG": {"quality": 95}, "WEBP": {"quality": 95, "method": 4}, "TIFF": {"compression": "tiff_deflate"}}[fmt]
    with atomic_path(path, "still") as tmp, _quiet_c_stderr():
        img.save(tmp, format=fmt, **options)


def rgbe(rgb: np.ndarray) -> np.ndarray:
    """float [H, W, 3] linear -> uint8 [H, W, 4] Radiance RGBE (Ward's shared-exponent pixels:
    mantissas m / 256 * 2^(e - 128); negative and NaN values as 0, the largest finite float kept)."""
    v = np.nan_to_num(np.asarray(rgb, np.float64), nan=0.0, posinf=np.finfo(np.float32).max)
    v = np.maximum(v, 0.0)
    top = v.max(axis=-1)
    mant, exp = np.frexp(top)  # top = mant * 2^exp, mant in [0.5, 1)
    scale = np.divide(mant * 256.0, top, out=np.zeros_like(top), where=top > 0)
    out = np.zeros(v.shape[:-1] + (4,), np.uint8)
    lit = top >= 1e-32
    out[..., :3] = np.where(lit[..., None], np.minimum(np.floor(v * scale[..., None]), 255), 0).astype(np.uint8)
    out[..., 3] = np.where(lit, exp + 128, 0).astype(np.uint8)
    return out


def radiance_bytes(rgb: np.ndarray) -> bytes:
    """A Radiance picture (.hdr): the header, then each scanline top-down in the adaptive
    run-length form (per channel, literal runs of up to 128 bytes), or flat for widths the
    run-length form cannot hold (under 8, over 32767)."""
    px = rgbe(rgb)
    h, w = px.shape[:2]
    head = f"#?RADIANCE\n# vkclouds {__version__}, linear light\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n".encode()
    if not 8 <= w <= 0x7FFF:
        return head + px.tobytes()
    starts = range(0, w, 128)
    marker = bytes((2, 2, w >> 8, w & 0xFF))
    lines = []
    for row in px:
        parts = [marker]
        for c in range(4):
            chan = row[:, c].tobytes()
            parts.extend(bytes((min(128, w - i),)) + chan[i : i + 128] for i in starts)
        lines.append(b"".join(parts))
    return head + b"".join(lines)


def write_radiance(path, rgb: np.ndarray) -> None:
    with atomic_path(path, "still") as tmp:
        tmp.write_bytes(radiance_bytes(rgb))


def write_exr(path, values: np.ndarray) -> None:
    """Half-float OpenEXR (the openexr package): [H, W] as one Y channel, [H, W, C] as RGB(A) or,
    for other channel counts, R, G, B, A in order."""
    import OpenEXR

    v = np.ascontiguousarray(np.asarray(values, np.float32).astype(np.float16))
    if v.ndim == 2:
        channels = {"Y": v}
    elif v.shape[2] in (3, 4):
        channels = {"RGBA"[: v.shape[2]]: v}
    else:
        channels = {"RGBA"[i]: np.ascontiguousarray(v[..., i]) for i in range(v.shape[2])}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f, _quiet_c_stderr():
            f.write(str(tmp))


def noise_preview(volume: np.ndarray, slices: int = 4, gap: int = 4) -> np.ndarray:
    """uint8 picture of ``slices`` z-slices side by side, one row per channel, plus a tiled 2x2
    copy of the first slice so the seams can be checked by eye. ``volume`` is float [z,y,x(,c)]."""
    vol = volume if volume.ndim == 4 else volume[..., None]
    n, _, _, chans = vol.shape
    zs = [int(round(i * n / slices)) for i in range(slices)]
    tiles = []
    for c in range(chans):
        row = [vol[z, :, :, c] for z in zs]
        row.append(np.tile(vol[zs[0], :, :, c], (2, 2))[::2, ::2])  # the tiling check, at the same scale
        tiles.append(row)
    h = n * chans + gap * (chans - 1)
    w = n * (slices + 1) + gap * slices
    out = np.full((h, w), 0.12, np.float32)
    for r, row in enumerate(tiles):
        for i, img in enumerate(row):
            out[r * (n + gap) : r * (n + gap) + n, i * (n + gap) : i * (n + gap) + n] = img
    return (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)


# ---------------------------------------------------------------- image sequences
_PERCENT_RE = re.compile(r"%(0?\d{0,2})d")
_CONVERSION_RE = re.compile(r"%[-#0 +]*\d*(\.\d+)?[a-zA-Z]")  # any printf conversion: %d, %04d, %s


def is_sequence_pattern(path: str) -> bool:
    """``clouds_%04d.png`` or ``clouds_{frame}.png`` / ``{frame:05d}``: one image per frame."""
    text = str(path)
    return "{" in text or bool(_CONVERSION_RE.search(text.replace("%%", "")))


def sequence_path(pattern: str, i: int) -> str:
    return pattern.format(frame=i) if "{" in pattern else pattern % i


def sequence_frames(pattern: str) -> list[int]:
    """The frame numbers whose files exist for ``pattern`` (a checked sequence pattern), sorted:
    the folder is listed once and each name that fits the pattern is parsed back."""
    text = str(pattern)
    folder, name = os.path.split(text)
    if "{" in name:
        parts = [re.escape(lit) + ("" if field is None else r"\s*(\d+)") for lit, field, _, _ in string.Formatter().parse(name)]
    else:  # (a width without a 0 pads with spaces)
        parts = [
            r"\s*(\d+)" if _PERCENT_RE.fullmatch(tok) else re.escape(tok.replace("%%", "%")) for tok in re.split(r"(%%|%0?\d{0,2}d)", name) if tok
        ]
    rx = re.compile("".join(parts) + "$")
    try:
        names = os.listdir(folder or ".")
    except OSError as exc:
        raise OutputError(f"cannot list {folder or '.'} for {text}: {exc.strerror or exc}") from None
    found = set()
    for n in names:
        m = rx.match(n)
        if m and sequence_path(text, int(m.group(1))) == os.path.join(folder, n):
            found.add(int(m.group(1)))
    return sorted(found)


def _decimal(text: str) -> int | None:
    text = text.strip()
    return int(text) if text.isascii() and text.isdigit() else None


def check_sequence_pattern(pattern: str, frames: int = 1, kind: str | None = "still", writable: bool = True) -> None:
    """OutputError unless ``pattern`` holds exactly one frame number ({frame}, {frame:04d} or
    %04d, nothing else to fill in), names a ``kind`` format (still by default; None: any) and,
    with ``writable`` (an output, not an input), gives writable names for frame 0 and for the
    last frame."""
    text = str(pattern)
    bad = f"bad sequence pattern {text!r}: "
    if "{" in text:
        try:
            fields = [(name, spec, conv) for _, name, spec, conv in string.Formatter().parse(text) if name is not None]
        except ValueError as exc:
            raise OutputError(bad + f"{exc} (use {{frame}} or {{frame:04d}})") from None
        if [f[0] for f in fields] != ["frame"]:
            raise OutputError(bad + "it must hold {frame} once and no other {field} (write {{ and }} for braces)")
        try:
            names = [text.format(frame=i) for i in (0, 1)]
        except (ValueError, TypeError, KeyError, IndexError) as exc:
            raise OutputError(bad + f"{exc} (use {{frame}} or {{frame:04d}})") from None
        _, spec, conv = fields[0]
        field = "{frame" + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"
        if not all(_decimal(field.format(frame=i)) == i for i in (0, 1, 10, 12345)):
            raise OutputError(bad + "the {frame} field must write the frame's number in digits (use {frame} or {frame:04d})")
    else:
        convs = _PERCENT_RE.findall(text.replace("%%", ""))
        rest = _PERCENT_RE.sub("", text.replace("%%", ""))
        if len(convs) != 1 or "%" in rest:
            raise OutputError(bad + "it must hold one %d (or %04d) and no other % conversion (write %% for a percent sign)")
        names = [text % i for i in (0, 1)]
    if names[0] == names[1]:
        raise OutputError(bad + "the frame number does not change the file name")
    if not writable:
        if kind is not None and Path(names[0]).suffix.lower() not in KIND_EXTENSIONS[kind]:
            raise OutputError(bad + f"frames are {', '.join(KIND_EXTENSIONS[kind])} images")
        return
    check_writable(names[0], kind)
    check_writable(sequence_path(text, max(0, frames - 1)), kind)


# ---------------------------------------------------------------- animations
GIF_MEMORY_LIMIT = 2 << 30  # a GIF is encoded from all its frames at once
GIF_MAX_FPS = 50.0  # delays are whole centiseconds; browsers play 0 and 1 cs at 10 fps
GIF_MIN_FPS = 100.0 / 65535  # the longest delay a GIF can store


def ffmpeg_exe() -> str:
    imageio_ffmpeg = need("imageio_ffmpeg", "writing a video")
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # noqa: BLE001 - any failure to find it is the same for the user
        raise OutputError(f"cannot write a video: no ffmpeg ({exc}); pip install 'vkclouds[video]'") from None


def video_frame_count(path: str, timeout_s: float = 600.0) -> int:
    """Frames in a video, counted by ffmpeg (stream copy: no decode)."""
    cmd = [ffmpeg_exe(), "-nostdin", "-v", "error", "-i", str(path), "-map", "0:v:0", "-c", "copy", "-f", "null", "-"]
    cmd.insert(-1, "-progress")
    cmd.insert(-1, "pipe:1")
    proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise OutputError(f"ffmpeg cannot read {path} back: {_last_line(proc.stderr)}")
    frames = [int(m) for m in re.findall(rb"^frame=(\d+)", proc.stdout, re.M)]
    return frames[-1] if frames else 0


def _last_line(raw: bytes) -> str:
    lines = [ln.strip() for ln in raw.decode("utf-8", "replace").splitlines() if ln.strip()]
    return lines[-1] if lines else "no message"


class _Ffmpeg:
    """Raw RGB frames piped into the bundled ffmpeg; its exit status and the frame count of what
    it wrote are checked, so a failed encode (a full disk, a killed encoder) is an error."""

    TIMEOUT_S = 600.0

    def __init__(self, out: Path, ext: str, fps: float, size: tuple[int, int]):
        self.out, self.size, self.frames = out, size, 0
        w, h = size
        codec = (
            ["-c:v", "libvpx-vp9", "-b:v", "0", "-crf", "24", "-row-mt", "1"]
            if ext == ".webm"
            else ["-c:v", "libx264", "-crf", "12", "-preset", "medium"]
        )
        muxer = {".mp4": "mp4", ".mov": "mov", ".mkv": "matroska", ".webm": "webm"}[ext]
        self.cmd = [
            ffmpeg_exe(),
            "-nostdin",
            "-y",
            "-v",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{w}x{h}",
            "-r",
            f"{fps:g}",
            "-i",
            "pipe:0",
            "-an",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            *codec,
            "-pix_fmt",
            "yuv420p",
            "-f",
            muxer,
            str(out),
        ]
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(self.cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log)

    def _failure(self, what: str) -> OutputError:
        self.log.seek(0)
        return OutputError(f"cannot write {what}: ffmpeg failed (exit {self.proc.returncode}): {_last_line(self.log.read())}")

    def add(self, rgb: np.ndarray, what: str) -> None:
        if rgb.shape[1::-1] != self.size:
            raise OutputError(f"cannot write {what}: frame of {rgb.shape[1]}x{rgb.shape[0]} in a {self.size[0]}x{self.size[1]} video")
        try:
            self.proc.stdin.write(np.ascontiguousarray(rgb[..., :3]).tobytes())
        except (BrokenPipeError, OSError):
            self.abort()
            raise self._failure(what) from None
        self.frames += 1

    def finish(self, what: str) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=self.TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.abort()
            raise OutputError(f"cannot write {what}: ffmpeg did not finish within {self.TIMEOUT_S:.0f} s") from None
        if self.proc.returncode != 0:
            raise self._failure(what)
        got = video_frame_count(str(self.out))
        if got != self.frames:
            raise OutputError(f"cannot write {what}: ffmpeg wrote {got} of {self.frames} frames")
        self.log.close()

    def abort(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        with contextlib.suppress(OSError):
            self.proc.stdin.close()


def write_aov_exr(path, beauty: np.ndarray, aovs: dict[str, np.ndarray]) -> None:
    """One multi-layer OpenEXR (the channel names compositors read: R, G, B for the beauty in
    linear light, half float, unclipped from an HDR render (or decoded from 8-bit sRGB);
    ``depth.Z`` float; ``normal.X/Y/Z`` half; ``mask.sea``, ``mask.background``,
    ``mask.objects``, ``mask.sky`` half), written atomically."""
    import OpenEXR

    if beauty.dtype.kind == "f":
        lin = np.asarray(beauty[..., :3], np.float32)
    else:
        lin = srgb_to_linear(np.asarray(beauty[..., :3], np.float32) / 255.0, np.float32)
    channels = {"RGB": np.ascontiguousarray(lin.astype(np.float16))}
    if "depth" in aovs:
        channels["depth.Z"] = np.ascontiguousarray(aovs["depth"].astype(np.float32))
    if "normal" in aovs:
        for i, axis in enumerate("XYZ"):
            channels[f"normal.{axis}"] = np.ascontiguousarray(aovs["normal"][..., i].astype(np.float16))
    if "mask" in aovs:
        for i, part in enumerate(("sea", "background", "objects", "sky")):
            channels[f"mask.{part}"] = np.ascontiguousarray(aovs["mask"][..., i].astype(np.float16))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path, "still") as tmp:
        with OpenEXR.File(header, channels) as f, _quiet_c_stderr():
            f.write(str(tmp))


class AnimationWriter:
    """Frames to an animated GIF (Pillow), a video (the bundled ffmpeg) or an image sequence.
    The GIF and the video are written to a temp file and renamed only when complete and
    verified; the target is checked when the writer is made, before any rendering."""

    def __init__(self, path: str, fps: float, frames: int = 1, size: tuple[int, int] | None = None):
        self.path, self.fps, self.size = str(path), fps, size
        self.ext = Path(self.path).suffix.lower()
        self.frames: list[np.ndarray] = []
        self._video = None
        self._ctx = None
        self.written: list[str] = []
        if is_sequence_pattern(self.path):
            self.kind = "sequence"
            check_sequence_pattern(self.path, frames)
        else:
            check_writable(self.path, "animation")
            self.kind = "gif" if self.ext == ".gif" else "video"
        if self.kind == "gif" and not GIF_MIN_FPS <= fps <= GIF_MAX_FPS:
            raise OutputError(
                f"cannot write {self.path} at {fps:g} fps: a GIF stores each frame's delay in hundredths of a second, "
                f"from 2 (browsers play shorter delays at 10 fps) to 65535, so {GIF_MIN_FPS:.4f} to {GIF_MAX_FPS:g} fps; "
                f"use a video (.mp4, .webm) or a sequence"
            )
        if self.kind == "gif" and size is not None:
            need = frames * size[0] * size[1] * 4
            if need > GIF_MEMORY_LIMIT:
                raise OutputError(
                    f"cannot write {self.path}: a GIF is encoded from all its frames at once, and {frames} frames of "
                    f"{size[0]}x{size[1]} need {need / 2**30:.1f} GiB; use .mp4 or .webm, a PNG sequence, or fewer frames"
                )
        if self.kind == "video":
            ffmpeg_exe()

    def __enter__(self):
        if self.kind == "video":
            self._ctx = atomic_path(self.path, "animation")
            self._tmp = self._ctx.__enter__()
        return self

    def add(self, rgb: np.ndarray, index: int | None = None) -> None:
        """Append a frame; a sequence takes its global frame ``index`` (shards write theirs only)."""
        if self.kind == "sequence":
            p = sequence_path(self.path, len(self.written) if index is None else index)
            write_image(p, rgb)
            self.written.append(p)
        elif self.kind == "gif":
            self.frames.append(np.ascontiguousarray(rgb))
        else:
            if self._video is None:
                self._video = _Ffmpeg(self._tmp, self.ext, self.fps, (rgb.shape[1], rgb.shape[0]))
            self._video.add(rgb, self.path)

    def __exit__(self, exc_type, exc, tb):
        if self.kind == "video":
            if exc_type is None:
                try:
                    if self._video is None:
                        raise OutputError(f"cannot write {self.path}: no frames")
                    self._video.finish(self.path)
                except BaseException as err:
                    if self._video is not None:
                        self._video.abort()
                    self._ctx.__exit__(type(err), err, err.__traceback__)
                    raise
            elif self._video is not None:
                self._video.abort()
            result = self._ctx.__exit__(exc_type, exc, tb)
            if exc_type is None:
                self.written.append(self.path)
            return result
        if self.kind == "gif" and exc_type is None and self.frames:
            imgs = [Image.fromarray(f) for f in self.frames]
            with atomic_path(self.path, "animation") as tmp:
                imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:], duration=10 * max(2, round(100 / self.fps)), loop=0)
            self.written.append(self.path)
        return False


def regular_file_problem(path: str) -> str | None:
    """Why ``path`` is no file an image can be read from without blocking (a FIFO, a device, a
    socket, a folder), or None for a regular file or a name that does not exist."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    return _not_regular(mode)


def _png_stream_complete(path: str) -> bool:
    """True if the PNG's IDAT stream inflates completely (zlib checks its Adler-32, which Pillow
    stops short of: a PNG with corrupt data but valid chunk CRCs can decode to garbage)."""
    inflate = zlib.decompressobj()
    with open(path, "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            return False
        while True:
            head = f.read(8)
            if len(head) < 8:
                return False
            length, kind = struct.unpack(">I4s", head)
            data = f.read(length)
            f.read(4)  # the CRC: Image.verify() has checked it
            if kind == b"IDAT":
                try:
                    inflate.decompress(data, 0)
                except zlib.error:
                    return False
            elif kind == b"IEND":
                return inflate.eof


def complete_image(path: str, size: tuple[int, int] | None = None) -> bool:
    """True if ``path`` is a whole image file of the format its extension names and, given
    ``size`` (width, height), of that size: it decodes to the last pixel (PNG's zlib stream to its
    checksum). What a resumed sequence skips: anything else (another size, a truncated JPEG, a
    PNG with corrupt data) is rendered again. A FIFO, a device or a folder is not read."""
    if regular_file_problem(path) is not None or not os.path.exists(path):
        return False
    fmt = STILL_FORMATS.get(Path(path).suffix.lower())
    if fmt == "EXR":
        try:
            import OpenEXR

            with OpenEXR.File(str(path)) as f:
                pixels = next(iter(f.channels().values())).pixels
            return size is None or (pixels.shape[1], pixels.shape[0]) == tuple(size)
        except Exception:  # OpenEXR raises plain exceptions for a damaged file
            return False
    try:
        with Image.open(path) as img:
            if img.format != fmt or (size is not None and img.size != tuple(size)):
                return False
            img.verify()
        with Image.open(path) as img:
            img.load()
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError):
        return False
    return fmt != "PNG" or _png_stream_complete(path)


def read_image(path: str) -> np.ndarray:
    what = regular_file_problem(path)
    if what is not None:
        raise OutputError(f"cannot read {path}: it is {what}, not an image file")
    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"))
    except (OSError, ValueError) as exc:
        raise OutputError(f"cannot read {path}: {exc}") from None
