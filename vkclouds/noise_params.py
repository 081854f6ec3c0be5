"""Noise-volume parameters: one frozen dataclass, validated before any GPU work."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import numpy as np

from vkclouds.errors import ConfigError
from vkclouds.schema import check_dataclass, param

MAPPINGS = ("cos", "linear")
# format -> (channels it holds, numpy dtype of the stored texels)
FORMATS = {
    "r8": (1, np.uint8),
    "rgba8": (4, np.uint8),
    "r16f": (1, np.float16),
    "rgba16f": (4, np.float16),
    "r32f": (1, np.float32),
    "rgba32f": (4, np.float32),
}
MAX_SUPERSAMPLE = 8


def default_format(channels: int) -> str:
    """The one rule for an unspecified format, for `vkclouds noise`, presets and the renderer alike:
    half floats (smooth displacement, no 8-bit steps), one channel or four."""
    return "r16f" if channels == 1 else "rgba16f"


@dataclass(frozen=True)
class NoiseParams:
    size: int = param(128, 4, 65536, unit="voxels", doc="voxels per axis of the tileable volume (also at most the device's maxImageDimension3D)")
    cells: tuple[int, ...] = param(
        (8,), kind="cells", unit="cells", doc="cell count per axis (the tiling period), 1 to size/2, per channel: 8, or 4,8,16,32 for octaves"
    )
    supersample: int = param(5, 1, MAX_SUPERSAMPLE, unit="per axis", doc="sub-samples per axis per voxel (5: 125 a voxel)")
    seed: int = param(0, 0, 2**64 - 1, doc="hash seed of the feature points")
    mapping: str = param("cos", choices=MAPPINGS, doc="cos(d) round gradient, or linear 1 - d")
    invert: bool = param(False, doc="store 1 - value")
    format: str = param("auto", choices=("auto", *FORMATS), doc="stored texel format; auto: r16f for one channel, rgba16f for several")
    origin: tuple[int, int, int] = field(default=(0, 0, 0))  # voxel offset of the domain (tests)

    def __post_init__(self):
        cells = self.cells
        cells = (cells,) if isinstance(cells, int) and not isinstance(cells, bool) else cells
        if isinstance(cells, (tuple, list)) and all(isinstance(c, int) and not isinstance(c, bool) for c in cells):
            object.__setattr__(self, "cells", tuple(cells))
        if self.format is None:
            object.__setattr__(self, "format", "auto")
        object.__setattr__(self, "origin", tuple(int(o) for o in self.origin))

    @property
    def channels(self) -> int:
        return len(self.cells)

    @property
    def stored(self) -> str:
        """The texel format: ``format``, or for ``auto`` the one rule, default_format()."""
        return default_format(len(self.cells)) if self.format == "auto" else self.format

    @property
    def dtype(self):
        return FORMATS[self.stored][1]

    def identity(self) -> dict:
        """Every parameter that changes the bytes (``auto`` resolved): the cache's address and header."""
        return {**asdict(self), "format": self.stored}

    @property
    def subsamples(self) -> int:
        return self.size**3 * self.supersample**3

    def validate(self, max_size: int | None = None) -> NoiseParams:
        """Raise ConfigError naming the first bad parameter and its allowed range."""
        check_dataclass("noise", self)
        hi = max_size if max_size is not None else 4096
        if not 4 <= self.size <= hi:
            raise ConfigError(f"noise.size must be an integer from 4 to {hi} (maxImageDimension3D), got {self.size!r}")
        if not 1 <= len(self.cells) <= 4:
            raise ConfigError(f"noise.cells: give 1 to 4 cell counts (one per channel), got {len(self.cells)}")
        for c in self.cells:
            if not 1 <= c <= self.size // 2:
                raise ConfigError(f"noise.cells must each be from 1 to size/2 = {self.size // 2} (smaller cells alias), got {c}")
        if FORMATS[self.stored][0] < self.channels:
            raise ConfigError(f"noise.format {self.stored} holds 1 channel but {self.channels} cell counts were given; use rgba8, rgba16f or rgba32f")
        if any(o < 0 for o in self.origin):
            raise ConfigError(f"noise origin must be non-negative voxels, got {self.origin}")
        return self

    def cache_key(self, shader_digest: str) -> str:
        """Content address: every parameter that changes the bytes, plus the shader itself."""
        blob = json.dumps({**self.identity(), "shader": shader_digest}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:32]


def _pcg3d(v: np.ndarray) -> np.ndarray:
    """PCG3D on uint32 triples (last axis); the same maths as glsl/include/hash.glsl."""
    v = v.astype(np.uint32) * np.uint32(1664525) + np.uint32(1013904223)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    x = x + y * z
    y = y + z * x
    z = z + x * y
    x, y, z = x ^ (x >> np.uint32(16)), y ^ (y >> np.uint32(16)), z ^ (z >> np.uint32(16))
    x = x + y * z
    y = y + z * x
    z = z + x * y
    return np.stack([x, y, z], axis=-1)


def channel_key(seed: int, channel: int) -> tuple[int, int, int]:
    """The per-channel hash key (a uvec3 push constant) derived from the 64-bit seed."""
    with np.errstate(over="ignore"):
        v = np.array([seed & 0xFFFFFFFF, (seed >> 32) ^ 0x9E3779B9, (channel * 0x85EBCA6B) & 0xFFFFFFFF], np.uint32)
        k = _pcg3d(v)
    return tuple(int(x) for x in k)


def to_stored(values: np.ndarray, fmt: str) -> np.ndarray:
    """Float values in [0,1] as the texels of ``fmt`` (round-to-nearest like the GPU's unorm store)."""
    dtype = FORMATS[fmt][1]
    if dtype == np.uint8:
        return np.clip(np.floor(np.asarray(values, np.float64) * 255.0 + 0.5), 0, 255).astype(np.uint8)
    return np.asarray(values).astype(dtype)


def to_float(stored: np.ndarray) -> np.ndarray:
    if stored.dtype == np.uint8:
        return stored.astype(np.float32) / 255.0
    return stored.astype(np.float32)


def channel_means(data: np.ndarray) -> tuple[float, ...]:
    """The mean of each channel of stored texels ([..., channel]), as floats."""
    f = to_float(data)
    return tuple(float(f[..., c].mean(dtype=np.float64)) for c in range(f.shape[-1]))
