"""Every file vkclouds writes goes through here: atomic (temp file in the target folder, fsync,
rename), so a failure never leaves a half-written file. Noise exports (.npy, slice previews)
and PNG images; engine formats (KTX2, DDS, slice atlases) belong here too."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from vkclouds.errors import OutputError


def check_writable(path: str | os.PathLike) -> Path:
    """The folder ``path`` would be written in; OutputError if it cannot be (checked before any
    GPU work by the CLI, and again by atomic_path)."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise OutputError(f"cannot write {target}: it is a directory")
    if not folder.is_dir():
        raise OutputError(f"cannot write {target}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"cannot write {target}: folder {folder} is not writable")
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, keep_extension: bool = False):
    """Yield a temp path beside ``path``; on success it is renamed over ``path``, else removed.
    ``keep_extension``: the temp name ends like the target (for writers that pick the format by it)."""
    target = Path(path)
    folder = check_writable(target)
    try:
        suffix = ".tmp" + (target.suffix if keep_extension else "")
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result should get the usual mode
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        first = str(exc.strerror or exc).strip().splitlines()[0]
        raise OutputError(f"cannot write {target}: {first}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_bytes(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_npy(path, array: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array))


def write_png(path, rgb: np.ndarray) -> None:
    """Write uint8 [H, W] (grey), [H, W, 3] or [H, W, 4] as PNG with Pillow."""
    from PIL import Image

    arr = np.ascontiguousarray(rgb)
    if arr.dtype != np.uint8:
        raise ValueError(f"write_png wants uint8, got {arr.dtype}")
    img = Image.fromarray(arr)
    with atomic_path(path) as tmp:
        img.save(tmp, format="PNG")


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


VIDEO_EXTENSIONS = (".mp4", ".webm", ".mkv", ".mov")


def is_sequence_pattern(path: str) -> bool:
    """``clouds_%04d.png`` or ``clouds_{frame}.png``: one PNG per frame."""
    return "{frame" in str(path) or ("%" in str(path) and "d" in str(path).split("%", 1)[1])


def sequence_path(pattern: str, i: int) -> str:
    return pattern.format(frame=i) if "{frame" in pattern else pattern % i


class AnimationWriter:
    """Frames to an animated GIF (Pillow), a video (imageio with its bundled ffmpeg) or a PNG
    sequence; the GIF and the video are written to a temp file and renamed when complete."""

    def __init__(self, path: str, fps: float):
        self.path, self.fps = str(path), fps
        self.ext = Path(self.path).suffix.lower()
        self.frames: list[np.ndarray] = []
        self._video = None
        self._ctx = None
        self.written: list[str] = []
        if is_sequence_pattern(self.path):
            self.kind = "sequence"
            check_writable(sequence_path(self.path, 0))
        elif self.ext == ".gif":
            self.kind = "gif"
            check_writable(self.path)
        elif self.ext in VIDEO_EXTENSIONS:
            self.kind = "video"
            check_writable(self.path)
        else:
            raise OutputError(f"cannot write an animation to {self.path}: use .gif, {', '.join(VIDEO_EXTENSIONS)} or a pattern like clouds_%04d.png")

    def __enter__(self):
        if self.kind == "video":
            import imageio.v2 as imageio

            self._ctx = atomic_path(self.path, keep_extension=True)
            tmp = self._ctx.__enter__()
            codec = "libvpx-vp9" if self.ext == ".webm" else "libx264"
            self._video = imageio.get_writer(str(tmp), format="FFMPEG", fps=self.fps, codec=codec, macro_block_size=1, quality=8,
                                             ffmpeg_log_level="error")
        return self

    def add(self, rgb: np.ndarray) -> None:
        if self.kind == "sequence":
            p = sequence_path(self.path, len(self.written))
            write_png(p, rgb)
            self.written.append(p)
        elif self.kind == "gif":
            self.frames.append(np.ascontiguousarray(rgb))
        else:
            self._video.append_data(np.ascontiguousarray(rgb))
            self.written.append(self.path)

    def __exit__(self, exc_type, exc, tb):
        if self.kind == "video":
            self._video.close()
            return self._ctx.__exit__(exc_type, exc, tb)
        if self.kind == "gif" and exc_type is None and self.frames:
            from PIL import Image

            imgs = [Image.fromarray(f) for f in self.frames]
            with atomic_path(self.path) as tmp:
                imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:], duration=int(round(1000 / self.fps)), loop=0)
            self.written.append(self.path)
        return False
