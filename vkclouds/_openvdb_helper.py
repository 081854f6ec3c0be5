"""OpenVDB's side of vkclouds/vdb.py, run as a script by a Python whose ``pyopenvdb`` imports
(Debian's python3-openvdb is built for Debian's python3 and its numpy 1.x, which a virtual
environment with numpy 2 cannot load in process). It imports nothing of vkclouds.

    python3 _openvdb_helper.py probe              prints OpenVDB's version
    python3 _openvdb_helper.py write SPEC.json    writes spec["out"] from its grids' .npy files
    python3 _openvdb_helper.py read FILE.vdb DIR  writes DIR/index.json and a .npy a grid

A grid of the spec: name, npy ([i, j, k] index order, float32), voxel (m), origin (the world
position of voxel (0, 0, 0)'s centre), fog (a fog volume: 0 outside, inactive where 0), meta
(strings and numbers). The file's own metadata: spec["meta"]. Errors: one line on stderr,
exit 1."""

import json
import os
import sys

import numpy as np


def _transform(vdb, voxel, origin):
    # OpenVDB's matrices act on row vectors: the translation is the last row
    m = [[voxel, 0.0, 0.0, 0.0], [0.0, voxel, 0.0, 0.0], [0.0, 0.0, voxel, 0.0], [origin[0], origin[1], origin[2], 1.0]]
    return vdb.createLinearTransform(m)


def _meta(value):
    return value if isinstance(value, (str, bool, int, float)) else json.dumps(value)


def write(spec_path):
    import pyopenvdb as vdb  # (only where this script runs: not every Python that imports vkclouds has it)

    with open(spec_path) as f:
        spec = json.load(f)
    grids = []
    for g in spec["grids"]:
        data = np.ascontiguousarray(np.load(g["npy"]), np.float32)
        grid = vdb.FloatGrid(0.0)
        grid.copyFromArray(data, ijk=(0, 0, 0), tolerance=0.0)
        grid.prune(0.0)  # constant blocks (a fog volume's solid inside) as tiles
        grid.name = g["name"]
        grid.transform = _transform(vdb, g["voxel"], g["origin"])
        grid.gridClass = vdb.GridClass.FOG_VOLUME if g.get("fog") else vdb.GridClass.UNKNOWN
        for k, v in g.get("meta", {}).items():
            grid[k] = _meta(v)
        grids.append(grid)
    vdb.write(spec["out"], grids=grids, metadata={k: _meta(v) for k, v in spec.get("meta", {}).items()})


def read(path, out_dir):
    import pyopenvdb as vdb

    grids, meta = vdb.readAll(path)
    index = {"meta": {k: meta[k] for k in meta.keys()}, "grids": []}
    for n, grid in enumerate(grids):
        lo, hi = grid.evalActiveVoxelBoundingBox()
        shape = [max(0, b - a + 1) for a, b in zip(lo, hi, strict=True)]
        data = np.zeros(shape, np.float32)
        if all(shape):
            grid.copyToArray(data, ijk=lo)
        npy = os.path.join(out_dir, f"grid{n}.npy")
        np.save(npy, data)
        index["grids"].append(
            {
                "name": grid.name,
                "type": grid.valueTypeName,
                "class": str(grid.gridClass),
                "voxel": list(grid.transform.voxelSize()),
                "origin": list(grid.transform.indexToWorld((0, 0, 0))),
                "bbox_min": list(lo),
                "background": grid.background,
                "active": grid.activeVoxelCount(),
                "meta": {k: grid[k] for k in grid.metadata.keys()},
                "npy": npy,
            }
        )
    with open(os.path.join(out_dir, "index.json"), "w") as f:
        json.dump(index, f)


def main(argv):
    try:
        if argv[:1] == ["probe"]:
            import pyopenvdb as vdb

            grid = vdb.FloatGrid()
            grid.copyFromArray(np.ones((2, 2, 2), np.float32))  # numpy and OpenVDB agree
            print(".".join(map(str, vdb.LIBRARY_VERSION)))
        elif argv[:1] == ["write"] and len(argv) == 2:
            write(argv[1])
        elif argv[:1] == ["read"] and len(argv) == 3:
            read(argv[1], argv[2])
        else:
            print("usage: _openvdb_helper.py probe | write SPEC.json | read FILE.vdb DIR", file=sys.stderr)
            return 2
    except Exception as exc:  # noqa: BLE001 - one line for the caller, whatever OpenVDB raised
        print(f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
