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
def atomic_path(path: str | os.PathLike):
    """Yield a temp path beside ``path``; on success it is renamed over ``path``, else removed."""
    target = Path(path)
    folder = check_writable(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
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
        raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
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
