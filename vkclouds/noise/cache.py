"""Content-addressed cache of generated noise volumes under the user cache dir.

File layout: ``VKCNOISE1\\n``, an 8-byte little-endian header length, a JSON header (shape,
dtype, sha256 of the payload, channel means, parameters) and the raw texels. Anything that
does not check out (truncated, corrupt, wrong shape) is discarded and regenerated.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from vkclouds.writers import write_bytes

log = logging.getLogger("vkclouds.noise")
MAGIC = b"VKCNOISE1\n"


def cache_dir() -> Path:
    env = os.environ.get("VKCLOUDS_CACHE_DIR")
    if env:
        return Path(env) / "noise"
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("vkclouds")) / "noise"


def cache_path(key: str) -> Path:
    return cache_dir() / f"{key}.vkn"


def store(key: str, data: np.ndarray, means, params) -> Path | None:
    payload = np.ascontiguousarray(data).tobytes()
    header = json.dumps(
        {
            "shape": list(data.shape),
            "dtype": np.dtype(data.dtype).str,
            "sha256": hashlib.sha256(payload).hexdigest(),
            "means": [float(m) for m in means],
            "params": asdict(params),
        }
    ).encode()
    path = cache_path(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes(path, MAGIC + len(header).to_bytes(8, "little") + header + payload)
    except Exception as exc:  # a cache that cannot be written is not an error for the user
        log.warning("could not write the noise cache %s: %s", path, exc)
        return None
    return path


def load(key: str, shape, dtype):
    """(data, means) for ``key``, or None if absent or not valid (a bad file is removed)."""
    path = cache_path(key)
    try:
        raw = path.read_bytes()
    except OSError:
        return None
    try:
        if not raw.startswith(MAGIC):
            raise ValueError("bad magic")
        hlen = int.from_bytes(raw[len(MAGIC) : len(MAGIC) + 8], "little")
        start = len(MAGIC) + 8
        header = json.loads(raw[start : start + hlen])
        payload = raw[start + hlen :]
        if list(header["shape"]) != list(shape) or np.dtype(header["dtype"]) != np.dtype(dtype):
            raise ValueError("shape or dtype mismatch")
        if len(payload) != int(np.prod(shape)) * np.dtype(dtype).itemsize:
            raise ValueError(f"truncated ({len(payload)} bytes of payload)")
        if hashlib.sha256(payload).hexdigest() != header["sha256"]:
            raise ValueError("checksum mismatch")
        data = np.frombuffer(payload, dtype=dtype).reshape(shape).copy()
        return data, tuple(header["means"])
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as exc:
        log.warning("noise cache %s is invalid (%s): regenerating", path, exc)
        try:
            path.unlink()
        except OSError:
            pass
        return None
