"""Helpers of the export tests: a stored noise volume from the numpy reference, a KTX2 header read
field by field."""

from __future__ import annotations

import struct

import numpy as np

from vkclouds.exports import KTX2_IDENTIFIER
from vkclouds.noise_params import NoiseParams, to_stored
from vkclouds.worley.reference import reference_volume


def stored_volume(fmt: str, cells=(2,), n=16) -> np.ndarray:
    p = NoiseParams(size=n, cells=cells, supersample=1, format=fmt)
    return to_stored(reference_volume(p), p.stored)


def ktx2_header(raw: bytes) -> dict:
    assert raw[:12] == KTX2_IDENTIFIER
    names = ("vkFormat", "typeSize", "pixelWidth", "pixelHeight", "pixelDepth", "layerCount", "faceCount", "levelCount", "supercompression")
    h = dict(zip(names, struct.unpack_from("<9I", raw, 12), strict=True))
    h["dfdOffset"], h["dfdLength"], h["kvdOffset"], h["kvdLength"], h["sgdOffset"], h["sgdLength"] = struct.unpack_from("<4I2Q", raw, 48)
    h["levels"] = [struct.unpack_from("<3Q", raw, 80 + 24 * i) for i in range(h["levelCount"])]
    return h


def vdb_grid_array(grid: dict, shape) -> np.ndarray:
    """A grid read_vdb() gave (its active bounding box from bbox_min) as the dense array of
    ``shape`` from index (0, 0, 0), the inactive voxels at the background 0."""
    full = np.zeros(shape, np.float32)
    lo = grid["bbox_min"]
    full[tuple(slice(lo[a], lo[a] + grid["data"].shape[a]) for a in range(3))] = grid["data"]
    return full
