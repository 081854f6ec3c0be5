"""Painted weather maps (clouds.weather_map): a PNG, TIFF or EXR file, or a numpy array from the
Python API, read into the two channels the sea takes (glsl/include/sea.glsl: weather_at):

- coverage (red, or the grey of a one-channel map): the share of the sea's relief left there,
  0 a calm, flat sea, 1 the full relief;
- height (green, or the grey): how high the formations rise there, 0 to their full height.

8- and 16-bit integer maps are scaled to 0..1; float maps (EXR, float TIFF) are taken as they
are and clamped to 0..1. A bad map is a ConfigError of one line."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import png
from PIL import Image, UnidentifiedImageError

from vkclouds.errors import ConfigError

MAX_SIDE = 8192  # texels along a side (the least maxImageDimension2D Vulkan allows is 4096: checked again on the device)
EXR_MAGIC = b"\x76\x2f\x31\x01"


def _read_exr(p: Path) -> np.ndarray:
    import OpenEXR

    try:
        with OpenEXR.File(str(p)) as f:
            channels = f.channels()
            names = list(channels)
            if "RGBA" in channels or "RGB" in channels:
                return np.asarray(channels.get("RGBA", channels.get("RGB")).pixels, np.float32)
            if len(names) == 1:
                return np.asarray(channels[names[0]].pixels, np.float32)
            picked = [n for n in ("R", "G", "B", "A", "Y") if n in channels]
            if not picked:
                picked = sorted(names)
            return np.stack([np.asarray(channels[n].pixels, np.float32) for n in picked], -1)
    except Exception as e:  # the binding raises plain exceptions for a broken file
        raise ConfigError(f"clouds.weather_map: cannot read {p} as EXR: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None


def _read_image(p: Path) -> np.ndarray:
    try:
        with Image.open(p) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
                return np.asarray(im, np.uint16).astype(np.float32) / 65535.0
            if mode == "I":  # 16-bit PNGs open as 32-bit integers holding 0..65535
                return np.asarray(im, np.int64).astype(np.float32) / 65535.0
            if mode == "F":
                return np.asarray(im, np.float32)
            if mode in ("L", "RGB", "RGBA", "LA"):
                return np.asarray(im, np.uint8).astype(np.float32) / 255.0
            if mode == "P":
                return np.asarray(im.convert("RGBA"), np.uint8).astype(np.float32) / 255.0
            if mode == "1":
                return np.asarray(im.convert("L"), np.uint8).astype(np.float32) / 255.0
            raise ConfigError(f"clouds.weather_map: {p} has pixels of mode {mode}; use 8- or 16-bit grey, RGB or RGBA")
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as e:
        raise ConfigError(
            f"clouds.weather_map: cannot read {p} as an image ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'unreadable'})"
        ) from None


def _read_rgb16_png(p: Path) -> np.ndarray | None:
    """A 16-bit RGB(A) PNG, which Pillow narrows to 8 bits: read through pypng instead."""
    try:
        r = png.Reader(filename=str(p))
        w, h, rows, info = r.asDirect()
        if info.get("bitdepth") != 16 or info.get("planes", 1) < 2:
            return None
        a = np.vstack([np.asarray(row, np.uint16) for row in rows]).reshape(h, w, info["planes"])
        return a.astype(np.float32) / 65535.0
    except Exception:
        return None


def read_map(path: str | os.PathLike) -> np.ndarray:
    """The weather map file ``path`` as float32 [rows, columns, channels] (rows from the map's
    top), not yet checked (check_map)."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"clouds.weather_map: {p} does not exist")
    if not p.is_file():
        raise ConfigError(f"clouds.weather_map: {p} is not a file")
    try:
        with open(p, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise ConfigError(f"clouds.weather_map: cannot read {p}: {e.strerror or e}") from None
    if head[:4] == EXR_MAGIC:
        return _read_exr(p)
    if head.startswith(b"\x89PNG"):
        deep = _read_rgb16_png(p)
        if deep is not None:
            return deep
    return _read_image(p)


def check_map(a, what: str = "clouds.weather_map") -> np.ndarray:
    """A weather map's texels (a file's or an API caller's array, [rows, columns] or [rows,
    columns, 1, 3 or 4]) as float32 [rows, columns, 2]: coverage, height. ConfigError for a
    map with fewer than 2 texels a side, a wrong channel count, or a value that is not finite."""
    a = np.asarray(a)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        a = a.astype(np.float32) / 65535.0
    elif not np.issubdtype(a.dtype, np.floating):
        raise ConfigError(f"{what}: texels must be floats, 8- or 16-bit integers, got {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise ConfigError(f"{what}: a map is rows x columns (x channels), got an array of shape {a.shape}")
    h, w, n = a.shape
    if n not in (1, 3, 4):
        raise ConfigError(f"{what}: a map has 1 (grey), 3 (RGB) or 4 (RGBA) channels, got {n}")
    if h < 2 or w < 2:
        raise ConfigError(f"{what}: a map needs at least 2 x 2 texels, got {w} x {h}")
    if h > MAX_SIDE or w > MAX_SIDE:
        raise ConfigError(f"{what}: a map is at most {MAX_SIDE} texels a side, got {w} x {h}")
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise ConfigError(f"{what}: the map holds NaN or infinite values")
    pair = np.repeat(a[..., :1], 2, -1) if n == 1 else a[..., :2]
    return np.clip(pair, 0.0, 1.0)


def load_map(path: str | os.PathLike) -> np.ndarray:
    """read_map, then check_map, naming the file in every error."""
    return check_map(read_map(path), f"clouds.weather_map: {path}")
