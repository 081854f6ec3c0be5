"""Host memory, estimated before any work: the jobs whose peak grows with their size (panoramas,
cube maps, noise exports) refuse one that would not fit, with the figure, instead of being
killed half-way by the kernel. The estimates are measured peaks (RSS over the process's own
start, per pixel or voxel, on lavapipe), with a margin."""

from __future__ import annotations

from vkclouds.errors import DeviceLimitError

BASE = 300 << 20  # the process itself, the driver and the noise volume's cache
PANORAMA_PER_PIXEL = 230  # bytes a panorama pixel at the peak (the lookup's float64 grids), measured 207-209
CUBE_PER_PIXEL = 16  # bytes a face pixel (readback, faces, the KTX2 or PNG encoding), measured 13
VOLUME_FACTOR = 3  # a volume export's peak, in volumes (the readback and one converted copy)
BAKE_PER_VERTEX_FRAME = 32  # bytes a baked vertex a frame: positions, normals, occlusion (measured 29)
MORPH_PER_VERTEX_FRAME = 210  # ... written as morph targets of one .glb with occlusion (its chunk built and copied: measured 192)
VOLUME_FACTOR_LEVELS = 8  # ... with a mip chain or an atlas (measured 4.2 at 256^3, 7.6 reported at 512^3)


def available_bytes() -> int | None:
    """Memory this process can still take: MemAvailable, or a cgroup's limit less its use where
    that is smaller; None where neither can be read."""
    found = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
                    break
    except (OSError, ValueError):
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        if limit != "max":
            with open("/sys/fs/cgroup/memory.current") as f:
                found.append(int(limit) - int(f.read().strip()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def _gb(n: float) -> str:
    return f"{n / 2**30:.1f} GB"


def check_fits(need: int, what: str, hint: str, available: int | None = None) -> None:
    """DeviceLimitError unless ``need`` bytes fit in what the host has left."""
    have = available_bytes() if available is None else available
    if have is not None and BASE + need > have:
        raise DeviceLimitError(f"{what} needs about {_gb(BASE + need)} of memory at its peak and this machine has {_gb(have)} available: {hint}")


def panorama_bytes(width: int) -> int:
    face = max(16, width // 4)
    return width * (width // 2) * PANORAMA_PER_PIXEL + 6 * face * face * CUBE_PER_PIXEL


def cube_bytes(size: int) -> int:
    return 6 * size * size * CUBE_PER_PIXEL


def volume_bytes(size: int, texel_bytes: int, levels: bool) -> int:
    return size**3 * texel_bytes * (VOLUME_FACTOR_LEVELS if levels else VOLUME_FACTOR)


def bake_bytes(vertices: int, frames: int, morph: bool) -> int:
    """A bake-mesh run's peak over BASE: every frame held, and with ``morph`` the .glb built of them."""
    return vertices * frames * (MORPH_PER_VERTEX_FRAME if morph else BAKE_PER_VERTEX_FRAME)
