"""OpenVDB volumes (.vdb), written and read by OpenVDB itself: the noise volume (`vkclouds noise
-o worley.vdb`) and the cloud sea baked into a fog volume (`vkclouds bake-volume`), for path
tracers and DCC tools (Blender, Houdini) that render volumes.

OpenVDB's Python module (``pyopenvdb``) is Debian's python3-openvdb, built for Debian's own
python3 and its numpy 1.x: a virtual environment with numpy 2 cannot load it in process (it
crashes on import). So the grids are handed as .npy files to vkclouds/_openvdb_helper.py, run by
the first Python that imports both: ``VKCLOUDS_OPENVDB_PYTHON`` where it is set, else this
interpreter or the system's ``python3``. A missing module is one line naming the package to install."""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vkclouds.errors import ExtraMissing, OutputError
from vkclouds.writers import atomic_path

HELPER = Path(__file__).with_name("_openvdb_helper.py")
ENV = "VKCLOUDS_OPENVDB_PYTHON"
TIMEOUT_S = 600.0


@dataclass
class Grid:
    """One float grid: ``data`` in OpenVDB's index order ([i, j, k] along x, y, z), ``voxel``
    metres a voxel, ``origin`` the world position of voxel (0, 0, 0)'s centre; ``fog``: a fog
    volume (0 outside, the zeros left inactive)."""

    name: str
    data: np.ndarray
    voxel: float
    origin: tuple = (0.0, 0.0, 0.0)
    fog: bool = True
    meta: dict = field(default_factory=dict)


def _candidates() -> list[str]:
    if os.environ.get(ENV):  # the user's choice, alone
        return [os.environ[ENV]]
    found = [sys.executable, "/usr/bin/python3", shutil.which("python3") or ""]
    return list(dict.fromkeys(p for p in found if p))


@functools.cache
def _openvdb_python(candidates: tuple[str, ...]) -> tuple[str, str]:
    for py in candidates:
        try:
            proc = subprocess.run([py, str(HELPER), "probe"], capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if proc.returncode == 0:
            return py, proc.stdout.strip()
    if os.environ.get(ENV):
        raise ExtraMissing(f"{ENV}={os.environ[ENV]} cannot import OpenVDB's pyopenvdb with its numpy; point it at a Python that can")
    raise ExtraMissing(
        "writing .vdb needs OpenVDB's Python module (pyopenvdb), which no Python here imports: "
        f"apt install python3-openvdb (Debian, Ubuntu), or set {ENV} to a Python that has it"
    )


def openvdb_python() -> tuple[str, str]:
    """The interpreter that runs the helper and OpenVDB's version, or ExtraMissing (checked
    before any GPU work by the commands that write .vdb)."""
    return _openvdb_python(tuple(_candidates()))


def _helper(*args: str) -> None:
    py, _ = openvdb_python()
    try:
        proc = subprocess.run([py, str(HELPER), *args], capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise OutputError(f"OpenVDB did not finish within {TIMEOUT_S:.0f} s") from None
    if proc.returncode != 0:
        lines = (proc.stderr or "").strip().splitlines() or [f"exit status {proc.returncode}"]
        raise OutputError(f"OpenVDB: {lines[-1]}")


def write_vdb(path: str, grids: list[Grid], meta: dict | None = None) -> None:
    """``grids`` into the .vdb ``path``, atomically (a temp file beside it, then renamed)."""
    openvdb_python()
    with tempfile.TemporaryDirectory(prefix="vkclouds-vdb-") as tmp, atomic_path(path) as out:
        spec = {"out": str(out), "meta": dict(meta or {}), "grids": []}
        for n, g in enumerate(grids):
            npy = os.path.join(tmp, f"grid{n}.npy")
            np.save(npy, np.ascontiguousarray(g.data, np.float32))
            spec["grids"].append(
                {"name": g.name, "npy": npy, "voxel": float(g.voxel), "origin": [float(v) for v in g.origin], "fog": g.fog, "meta": g.meta}
            )
        with open(os.path.join(tmp, "spec.json"), "w") as f:
            json.dump(spec, f)
        _helper("write", os.path.join(tmp, "spec.json"))


def read_vdb(path: str) -> dict:
    """What OpenVDB reads back from ``path``: {"meta": the file's, "grids": [{"name", "class",
    "voxel", "origin", "bbox_min", "active", "meta", "data"}]}, each grid's active bounding box
    as an array from voxel bbox_min."""
    with tempfile.TemporaryDirectory(prefix="vkclouds-vdb-") as tmp:
        _helper("read", str(path), tmp)
        with open(os.path.join(tmp, "index.json")) as f:
            index = json.load(f)
        for g in index["grids"]:
            g["data"] = np.load(g.pop("npy"))
    return index
