"""Content-addressed cache of generated noise volumes under the user cache dir.

File layout (``.vkn``): ``VKCNOISE2\\n``, an 8-byte little-endian header length, the 32-byte
sha256 of the header, the JSON header (format version, key, shape, dtype, sha256 and length of
the payload, channel means, parameters) and the raw texels. Nothing read is trusted: a file
that is not a regular file, is truncated, fails either checksum, or whose header disagrees with
the requested key, parameters, shape or dtype, or whose means disagree with its own payload,
is discarded with a warning and the volume regenerated.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import stat
from pathlib import Path

import numpy as np
from platformdirs import user_cache_dir

from vkclouds.noise_params import channel_means
from vkclouds.writers import sweep_stale_temps, write_bytes

log = logging.getLogger("vkclouds.worley")
MAGIC = b"VKCNOISE2\n"
VERSION = 2
MAX_HEADER = 1 << 16


class CacheInvalid(ValueError):
    pass


def cache_dir() -> Path:
    env = os.environ.get("VKCLOUDS_CACHE_DIR")
    if env:
        return Path(env) / "noise"

    return Path(user_cache_dir("vkclouds")) / "noise"


def cache_path(key: str) -> Path:
    return cache_dir() / f"{key}.vkn"


def _header(key: str, data: np.ndarray, payload: bytes, means, params) -> dict:
    return {
        "version": VERSION,
        "key": key,
        "shape": list(data.shape),
        "dtype": np.dtype(data.dtype).str,
        "payload_bytes": len(payload),
        "sha256": hashlib.sha256(payload).hexdigest(),
        "means": [float(m) for m in means],
        "params": _jsonable(params.identity()),
    }


def _jsonable(obj):
    return json.loads(json.dumps(obj))  # tuples -> lists, as they come back from a file


def encode(key: str, data: np.ndarray, means, params) -> bytes:
    payload = np.ascontiguousarray(data).tobytes()
    header = json.dumps(_header(key, data, payload, means, params), sort_keys=True).encode()
    return MAGIC + len(header).to_bytes(8, "little") + hashlib.sha256(header).digest() + header + payload


def store(key: str, data: np.ndarray, means, params) -> Path | None:
    path = cache_path(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale_temps(path.parent)
        write_bytes(path, encode(key, data, means, params))
    except Exception as exc:  # a cache that cannot be written is not an error for the user
        log.warning("could not write the noise cache %s: %s", path, exc)
        return None
    return path


def _read_regular(path: Path) -> bytes | None:
    """The file's bytes; None if absent. A FIFO, device or directory in its place is never
    opened for reading (a FIFO would block forever): CacheInvalid."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(st.st_mode):
        raise CacheInvalid("not a regular file")
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped between lstat and open
            raise CacheInvalid("not a regular file")
        with os.fdopen(fd, "rb") as f:
            fd = -1
            return f.read()
    finally:
        if fd >= 0:
            os.close(fd)


def decode(raw: bytes, key: str, shape, dtype, params) -> tuple[np.ndarray, tuple[float, ...]]:
    """(data, means) from a cache file's bytes, or CacheInvalid saying what did not check out."""
    if not raw.startswith(MAGIC):
        raise CacheInvalid("bad magic")
    start = len(MAGIC) + 8 + 32
    if len(raw) < start:
        raise CacheInvalid("truncated header")
    hlen = int.from_bytes(raw[len(MAGIC) : len(MAGIC) + 8], "little")
    if not 2 <= hlen <= MAX_HEADER or len(raw) < start + hlen:
        raise CacheInvalid(f"bad header length {hlen}")
    header_bytes = raw[start : start + hlen]
    if hashlib.sha256(header_bytes).digest() != raw[len(MAGIC) + 8 : start]:
        raise CacheInvalid("header checksum mismatch")
    try:
        header = json.loads(header_bytes)
    except (ValueError, UnicodeDecodeError):
        raise CacheInvalid("header is not JSON") from None
    if not isinstance(header, dict):
        raise CacheInvalid("header is not an object")
    want_dtype = np.dtype(dtype)
    expected = {
        "version": VERSION,
        "key": key,
        "shape": list(shape),
        "dtype": want_dtype.str,
        "payload_bytes": int(np.prod(shape)) * want_dtype.itemsize,
        "params": _jsonable(params.identity()),
    }
    for name, value in expected.items():
        if header.get(name) != value:
            raise CacheInvalid(f"{name} is {header.get(name)!r}, expected {value!r}")
    payload = raw[start + hlen :]
    if len(payload) != expected["payload_bytes"]:
        raise CacheInvalid(f"payload is {len(payload)} bytes, expected {expected['payload_bytes']}")
    if hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise CacheInvalid("payload checksum mismatch")
    data = np.frombuffer(payload, dtype=want_dtype).reshape(shape).copy()
    means = header.get("means")
    if not isinstance(means, list) or len(means) != shape[-1] or not all(isinstance(m, float) and math.isfinite(m) for m in means):
        raise CacheInvalid(f"means {means!r} are not {shape[-1]} finite numbers")
    actual = channel_means(data)
    if any(abs(a - m) > 1e-6 for a, m in zip(actual, means, strict=True)):
        raise CacheInvalid(f"means {means} disagree with the payload's {list(actual)}")
    return data, tuple(actual)


def load(key: str, shape, dtype, params):
    """(data, means) for ``key``, or None if absent or not valid (a bad file is removed, with a
    warning, so the caller regenerates it)."""
    path = cache_path(key)
    try:
        raw = _read_regular(path)
        if raw is None:
            return None
        return decode(raw, key, shape, dtype, params)
    except (CacheInvalid, OSError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        log.warning("noise cache %s is invalid (%s): regenerating", path, why)
        _discard(path)
        return None


def _discard(path: Path) -> None:
    try:
        if path.is_dir() and not path.is_symlink():
            return  # never delete a folder; the store below then fails and is only a warning
        path.unlink()
    except OSError:
        pass
