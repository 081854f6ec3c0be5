"""Colour: the one sRGB transfer function every layer uses (the config's sRGB colours to the
shaders' linear uniforms, 8- and 16-bit pictures to linear EXR, cube-map mips filtered in linear light)."""

from __future__ import annotations

import numpy as np


def srgb_to_linear(c, dtype=np.float64) -> np.ndarray:
    """sRGB-encoded values in 0..1 -> linear light (IEC 61966-2-1), computed in ``dtype``."""
    c = np.asarray(c, dtype)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(dtype, copy=False)


def linear_to_srgb(c, dtype=np.float64) -> np.ndarray:
    """Linear light in 0..1 -> sRGB-encoded values (IEC 61966-2-1), clipped to 0..1."""
    c = np.clip(np.asarray(c, dtype), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055).astype(dtype, copy=False)


def linear_to_srgb_u8(c) -> np.ndarray:
    """Linear light -> 8-bit sRGB, rounded to nearest."""
    return np.floor(linear_to_srgb(c) * 255.0 + 0.5).astype(np.uint8)
