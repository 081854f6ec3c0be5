"""Colour: the one sRGB transfer function every layer uses (the config's sRGB colours to the
shaders' linear uniforms, 8- and 16-bit pictures to linear EXR)."""

from __future__ import annotations

import numpy as np


def srgb_to_linear(c, dtype=np.float64) -> np.ndarray:
    """sRGB-encoded values in 0..1 -> linear light (IEC 61966-2-1), computed in ``dtype``."""
    c = np.asarray(c, dtype)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(dtype, copy=False)
