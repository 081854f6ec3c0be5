"""World meshes: glTF/OBJ files and the cloud shapes as objects, the cloud material on them
(welded, so no seam opens), the sea meeting them, culling, the bake for engines, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.meshes import seamed_sphere, split_cube, write_glb

from vkclouds.config import Config, WorldObject
from vkclouds.errors import ConfigError
from vkclouds.meshfiles import Mesh, count_triangles, load_mesh_file
from vkclouds.scene.meshes import is_watertight, weld


def test_files_load_with_their_seams_and_weld_by_position(tmp_path):
    import trimesh

    cube, sphere = split_cube(), seamed_sphere()
    write_glb(tmp_path / "cube.glb", cube)
    trimesh.Trimesh(sphere.positions, sphere.faces, process=False).export(tmp_path / "sphere.obj")
    c = load_mesh_file(tmp_path / "cube.glb")
    s = load_mesh_file(tmp_path / "sphere.obj")
    assert len(c.positions) == 24 and len(c.faces) == 12  # as the file has them: nothing merged on load
    assert count_triangles(tmp_path / "cube.glb") == 12 and count_triangles(tmp_path / "sphere.obj") == len(sphere.faces)
    wc, ws = weld(c), weld(s)
    assert len(wc.positions) == 8 and len(wc.faces) == 12 and is_watertight(wc.faces)
    # the seam column and the poles' copies are one vertex each
    assert len(ws.positions) == 12 * 24 - 24 + 2 and is_watertight(ws.faces)
    # every copy of a corner maps to one welded vertex with one normal: the corner's diagonal
    for v in range(8):
        copies = np.nonzero(wc.source == v)[0]
        assert len(copies) == 3
        assert np.allclose(wc.normals[v], np.sign(wc.positions[v]) / math.sqrt(3), atol=1e-9)


def test_a_non_manifold_mesh_welds_all_the_same():
    # three triangles on one edge, and a vertex two fans share
    p = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [0, 0, 0]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [5, 1, 4]])
    w = weld(Mesh(p, f, None))
    assert len(w.positions) == 5 and len(w.faces) == 3 and not is_watertight(w.faces)
    assert np.all(np.isfinite(w.normals)) and np.allclose(np.linalg.norm(w.normals, axis=1), 1.0)


def test_mesh_keys_are_checked(tmp_path):
    with pytest.raises(ConfigError, match=r"objects\[0\]: kind = \"mesh\" needs a path"):
        Config(objects=(WorldObject(kind="mesh"),)).validate()
    with pytest.raises(ConfigError, match=r"objects\[0\]\.path is for kind = \"mesh\""):
        Config(objects=(WorldObject(kind="puff", path="x.glb"),)).validate()
    with pytest.raises(ConfigError, match=r"objects\[0\]\.scale must not be 0"):
        Config(objects=(WorldObject(kind="puff", scale=(1.0, 0.0, 1.0)),)).validate()
    with pytest.raises(ConfigError, match=r"objects\[0\]\.material"):
        Config(objects=(WorldObject(kind="puff", material="glass"),)).validate()


def test_a_relative_mesh_path_is_read_beside_the_preset(tmp_path):
    from vkclouds.presets import load_preset

    (tmp_path / "models").mkdir()
    write_glb(tmp_path / "models" / "cube.glb", split_cube())
    preset = tmp_path / "scene.toml"
    preset.write_text('[[objects]]\nkind = "mesh"\npath = "models/cube.glb"\nmaterial = "cloud"\n')
    cfg = load_preset(str(preset))
    assert cfg.objects[0].path == str(tmp_path / "models" / "cube.glb")


@pytest.mark.parametrize(
    "text",
    [
        "v 0 0 0\nv 1 0 0\nv 0 1 0\n  f 1 2 3\n",  # an indented face line
        "v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r",  # classic Mac line ends
        "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\n\tf 1 2 3\r\n",
    ],
)
def test_meshes_obj_face_lines_count_indented_and_cr_only(tmp_path, text):
    (tmp_path / "t.obj").write_bytes(text.encode())
    assert count_triangles(tmp_path / "t.obj") == 1


def test_meshes_a_one_line_obj_is_counted_in_bounded_memory(tmp_path):
    """A 64 MB OBJ of one line (no face in it) is counted reading blocks, not the whole line: the
    count's own memory stays within a few blocks (it took twice the file's size before)."""
    import tracemalloc

    path = tmp_path / "one.obj"
    with path.open("wb") as f:
        for _ in range(64):
            f.write(b"v 0 0 0 " * (1 << 17))
    long_face = tmp_path / "face.obj"
    long_face.write_bytes(b"f" + b" 1" * 3_000_000 + b"\nf 1 2 3\n")
    tracemalloc.start()
    try:
        assert count_triangles(path) == 0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20, peak
    assert count_triangles(long_face) == 3_000_000 - 2 + 1
