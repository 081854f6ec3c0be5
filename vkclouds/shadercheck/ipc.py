"""Length-prefixed pickles over a child's stdin and stdout: how check-shaders talks to the
processes that run what may crash (the driver checks, driver.py; the Slang compiler, slang.py)."""

from __future__ import annotations

import os
import pickle
import select
import struct


def send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)) + data)
    stream.flush()


def _read_exact(fd: int, n: int, timeout: float | None) -> bytes | None:
    """``n`` bytes from ``fd``, None at end of file; TimeoutError when nothing comes in ``timeout``."""
    out = b""
    while len(out) < n:
        if timeout is not None and not select.select([fd], [], [], timeout)[0]:
            raise TimeoutError
        chunk = os.read(fd, n - len(out))
        if not chunk:
            return None
        out += chunk
    return out


def receive(fd: int, timeout: float | None = None):
    head = _read_exact(fd, 8, timeout)
    if head is None:
        return None
    body = _read_exact(fd, struct.unpack("<Q", head)[0], timeout)
    return None if body is None else pickle.loads(body)
