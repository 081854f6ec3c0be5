"""Progress bars for long work (tqdm), shown only on a terminal: nothing extra is printed when
stderr is not a TTY (pipes, CI logs) or with ``--quiet`` (``VKCLOUDS_QUIET=1``)."""

from __future__ import annotations

import os
import shutil
import sys

from tqdm import tqdm

_quiet = False


def set_quiet(on: bool) -> None:
    global _quiet
    _quiet = on


def enabled() -> bool:
    if _quiet or os.environ.get("VKCLOUDS_QUIET", "").strip().lower() in ("1", "true", "yes", "on"):
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def progress(iterable, *, total: int | None = None, desc: str = "", unit: str = "it"):
    """``iterable`` wrapped in a tqdm bar on a terminal, else unchanged."""
    if not enabled():
        return iterable

    # a terminal that reports no size (a bare pty) would hide the bar (tqdm hides bars past nrows):
    # 80 x 24 then
    size = shutil.get_terminal_size(fallback=(80, 24))
    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False, ncols=size.columns or 80, nrows=size.lines or 24, file=sys.stderr)
