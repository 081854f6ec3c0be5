"""The process's resident memory, as the memory and soak tests read it (cffi and driver memory are
native: Python's own counters do not see them)."""

from __future__ import annotations


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
