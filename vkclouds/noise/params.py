"""Noise-volume parameters: one frozen dataclass, validated before any GPU work."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import numpy as np

from vkclouds.errors import ConfigError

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
DEFAULT_OCTAVES = (4, 8, 16, 32)  # the multi-channel default: octaves for layered detail


@dataclass(frozen=True)
class NoiseParams:
    size: int = 128
    cells: tuple[int, ...] = (8,)
    supersample: int = 5
    seed: int = 0
    mapping: str = "cos"
    invert: bool = False
    format: str | None = None  # None: r8 for one channel, rgba8 for several
    origin: tuple[int, int, int] = field(default=(0, 0, 0))  # voxel offset of the domain (tests)

    def __post_init__(self):
        object.__setattr__(self, "cells", tuple(int(c) for c in self.cells) if not isinstance(self.cells, int) else (int(self.cells),))
        if self.format is None:
            object.__setattr__(self, "format", "r8" if len(self.cells) == 1 else "rgba8")
        object.__setattr__(self, "origin", tuple(int(o) for o in self.origin))

    @property
    def channels(self) -> int:
        return len(self.cells)

    @property
    def dtype(self):
        return FORMATS[self.format][1]

    @property
    def subsamples(self) -> int:
        return self.size**3 * self.supersample**3

    def validate(self, max_size: int | None = None) -> NoiseParams:
        """Raise ConfigError naming the first bad parameter and its allowed range."""
        hi = max_size if max_size is not None else 4096
        if not isinstance(self.size, int) or not 4 <= self.size <= hi:
            raise ConfigError(f"noise size must be an integer from 4 to {hi} (maxImageDimension3D), got {self.size!r}")
        if not 1 <= len(self.cells) <= 4:
            raise ConfigError(f"noise cells: give 1 to 4 cell counts (one per channel), got {len(self.cells)}")
        for c in self.cells:
            if not 1 <= c <= self.size // 2:
                raise ConfigError(f"noise cells must each be from 1 to size/2 = {self.size // 2} (smaller cells alias), got {c}")
        if not isinstance(self.supersample, int) or not 1 <= self.supersample <= MAX_SUPERSAMPLE:
            raise ConfigError(f"noise supersample must be an integer from 1 to {MAX_SUPERSAMPLE} (per axis), got {self.supersample!r}")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**64:
            raise ConfigError(f"noise seed must be an integer from 0 to 2^64-1, got {self.seed!r}")
        if self.mapping not in MAPPINGS:
            raise ConfigError(f"noise mapping must be one of {', '.join(MAPPINGS)}, got {self.mapping!r}")
        if self.format not in FORMATS:
            raise ConfigError(f"noise format must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if FORMATS[self.format][0] < self.channels:
            raise ConfigError(f"noise format {self.format} holds 1 channel but {self.channels} cell counts were given; use rgba8, rgba16f or rgba32f")
        if any(o < 0 for o in self.origin):
            raise ConfigError(f"noise origin must be non-negative voxels, got {self.origin}")
        return self

    def cache_key(self, shader_digest: str) -> str:
        """Content address: every parameter that changes the bytes, plus the shader itself."""
        blob = json.dumps({**asdict(self), "shader": shader_digest}, sort_keys=True)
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
