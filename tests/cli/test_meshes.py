"""World meshes: glTF/OBJ files and the cloud shapes as objects, the cloud material on them
(welded, so no seam opens), the sea meeting them, culling, the bake for engines, bad input."""

from __future__ import annotations

import json
import struct
import time

import pytest
from support import assert_one_line_error, cli
from support.meshes import preset_with

from vkclouds.errors import ConfigError
from vkclouds.meshfiles import MAX_TRIANGLES, count_triangles


def test_bake_mesh_cli_writes_a_sequence_and_says_what_an_open_mesh_is(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    lid = box.face_normals[:, 1] > 0.5
    trimesh.Trimesh(box.vertices, box.faces[~lid], process=False).export(tmp_path / "open.obj")  # an open box: no lid
    proc = cli("bake-mesh", str(tmp_path / "open.obj"), "-o", str(tmp_path / "open.glb"), "--scale", "10", "--edge", "1")
    assert proc.returncode == 0, proc.stderr
    assert "not watertight (as its input)" in proc.stdout
    proc = cli("bake-mesh", "torus", "-o", str(tmp_path / "t_%02d.glb"), "--frames", "3", "--sequence", "--edge", "1")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.glob("t_*.glb")) == ["t_00.glb", "t_01.glb", "t_02.glb"]
    assert "watertight" in proc.stdout and "not watertight" not in proc.stdout


def huge_glb(path, triangles: int, instances: int | None = None) -> None:
    """A .glb whose header says it holds a mesh of ``triangles`` (its buffer holds next to
    nothing: only the header is read before the budget refuses it); with ``instances``, that
    mesh instanced by so many nodes of the scene (children of one root)."""
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": 12}],
        "bufferViews": [{"buffer": 0, "byteLength": 12}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 0, "componentType": 5125, "count": 3 * triangles, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
    }
    if instances is not None:
        doc["nodes"] = [{"children": list(range(1, instances + 1))}] + [{"mesh": 0, "translation": [i, 0, 0]} for i in range(instances)]
        doc["scenes"], doc["scene"] = [{"nodes": [0]}], 0
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = b"\0" * 12
    body = struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)


@pytest.mark.parametrize(
    "case, contains",
    [
        ("missing", ("missing.glb", "no such file")),
        ("garbage", ("broken.glb", "not a valid glb")),
        ("empty", ("points.obj", "no triangles")),
        ("nan", ("nan.obj", "not finite")),
        ("huge", ("huge.glb", "10,000,000 triangles", f"{MAX_TRIANGLES:,}")),
        ("suffix", ("mesh.stl", ".glb, .gltf, .obj")),
    ],
)
def test_bad_meshes_are_one_line_and_exit_2(tmp_path, case, contains):
    name = {"missing": "missing.glb", "garbage": "broken.glb", "empty": "points.obj", "nan": "nan.obj", "huge": "huge.glb", "suffix": "mesh.stl"}[
        case
    ]
    path = tmp_path / name
    if case == "garbage":
        path.write_bytes(b"this is not a mesh" * 10)
    elif case == "empty":
        path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    elif case == "nan":
        path.write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    elif case == "huge":
        huge_glb(path, 10_000_000)
    elif case == "suffix":
        path.write_text("solid x\nendsolid x\n")
    preset = preset_with(tmp_path, f'path = "{name}"')
    proc = cli("capture", "--preset", preset, "--width", "32", "--height", "32", "-o", str(tmp_path / "out.png"))
    assert_one_line_error(proc, 2, contains=contains)
    assert not (tmp_path / "out.png").exists()


def instanced_glb(path, nodes: int, triangles: int = 5120) -> None:
    huge_glb(path, triangles, instances=nodes)


def test_meshes_triangle_budget_counts_every_instance(tmp_path):
    """500 nodes instancing one 5,120-triangle mesh draw 2.56 M triangles: refused from the
    header, before loading (it took 1.5 GB and a 65 s bake before), while 100 instances count
    512,000; a node cycle is a broken file, not a hang."""
    from vkclouds.meshfiles import check_mesh_file

    instanced_glb(tmp_path / "many.glb", 500)
    assert count_triangles(tmp_path / "many.glb") == 500 * 5120
    with pytest.raises(ConfigError, match=r"2,560,000 triangles, more than the 2,000,000"):
        check_mesh_file(tmp_path / "many.glb")
    instanced_glb(tmp_path / "some.glb", 100)
    assert count_triangles(tmp_path / "some.glb") == 512_000
    t0 = time.perf_counter()
    proc = cli("bake-mesh", str(tmp_path / "many.glb"), "-o", str(tmp_path / "out.glb"))
    assert_one_line_error(proc, 2, ["many.glb", "2,560,000 triangles"])
    assert time.perf_counter() - t0 < 20 and not (tmp_path / "out.glb").exists()
    cycle = {
        "asset": {"version": "2.0"},
        "accessors": [{"componentType": 5126, "count": 3, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"children": [1]}, {"mesh": 0, "children": [0]}],  # 0 -> 1 -> 0
        "scenes": [{"nodes": [0]}],
    }
    (tmp_path / "cycle.gltf").write_text(json.dumps(cycle))
    with pytest.raises(ConfigError, match="cycle in the node tree"):
        count_triangles(tmp_path / "cycle.gltf")


@pytest.mark.parametrize(
    "case, text",
    [
        ("welded", "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"),  # every corner one point
        ("zero", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),  # index 0: no vertex
        ("collinear", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 3 2 1\n"),  # corners on a line
    ],
)
@pytest.mark.parametrize("command", ["capture", "bake-mesh"])
def test_meshes_whose_triangles_all_vanish_hold_no_triangles(tmp_path, case, text, command):
    """Triangles that collapse when welded, or whose corners lie on a line: "holds no triangles",
    exit 2, before any GPU work (before: IndexError, or NaN written after the GPU work)."""
    (tmp_path / f"{case}.obj").write_text(text)
    if command == "capture":
        preset = preset_with(tmp_path, f'path = "{case}.obj"')
        proc = cli("capture", "--preset", preset, "--width", "32", "--height", "32", "-o", str(tmp_path / "out.png"))
    else:
        proc = cli("bake-mesh", str(tmp_path / f"{case}.obj"), "-o", str(tmp_path / "out.glb"))
    if case == "zero":  # trimesh reads index 0 of a one-based OBJ as no triangle, or as a vanished one
        assert_one_line_error(proc, 2, [f"{case}.obj", "no triangles"])
    else:
        assert_one_line_error(proc, 2, [f"{case}.obj", "it holds no triangles", "no area"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("out")]


@pytest.mark.parametrize("scale", ["0", "0,1,1", "nan", "abc", "1e5", "1,2", "inf,1,1", "1e-5"])
def test_bake_mesh_scale_is_one_rule_and_one_line(tmp_path, scale):
    """--scale: one factor or three, each finite from 1e-4 to 1e4 in size; one message for both
    forms (before: an internal ArgumentTypeError, or IndexError/NaN after the work for 0)."""
    proc = cli("bake-mesh", "puff", f"--scale={scale}", "-o", str(tmp_path / "out.glb"))
    assert_one_line_error(proc, 2, ["--scale must be one number or three", "from 1e-4 to 1e4", repr(scale)])


@pytest.mark.parametrize(
    "args, contains",
    [
        (["-o", "{missing}/nope/a.glb"], ["folder", "does not exist"]),
        (["-o", "a{b}.glb", "--sequence", "--frames", "2"], ["bad sequence pattern", "{frame}"]),
        (["-o", "d_%04d_%04d.glb", "--sequence", "--frames", "2"], ["bad sequence pattern", "one %d"]),
        (["-o", "d_%s.glb", "--sequence", "--frames", "2"], ["bad sequence pattern", "one %d"]),
        (["-o", "{missing}/nope/d_%04d.glb", "--sequence", "--frames", "2"], ["folder", "does not exist"]),
    ],
)
def test_bake_mesh_checks_its_output_before_the_work(tmp_path, args, contains):
    """The output's folder and the sequence pattern (capture's rules) are checked first: in well
    under the bake's time, and no internal error (KeyError, TypeError) for a bad pattern."""
    args = [a.replace("{missing}", str(tmp_path / "gone")) for a in args]
    t0 = time.perf_counter()
    proc = cli("bake-mesh", "puff", "--frames", "2", *args, cwd=tmp_path) if "--frames" not in args else cli("bake-mesh", "puff", *args, cwd=tmp_path)
    assert_one_line_error(proc, 2, contains)
    assert time.perf_counter() - t0 < 8
    assert not list(tmp_path.glob("*.glb"))


def test_bake_mesh_estimates_size_and_memory_before_the_work(tmp_path, monkeypatch):
    """10,000 frames of the default puff would make a 15 GB .glb: refused first, with the number
    of frames one file can hold; what the host cannot hold is refused with the figure."""
    from vkclouds import bake as bake_module
    from vkclouds import hostmem
    from vkclouds.errors import DeviceLimitError, OutputError

    t0 = time.perf_counter()
    proc = cli("bake-mesh", "puff", "--frames", "10000", "-o", str(tmp_path / "f.glb"))
    assert_one_line_error(proc, 2, ["10000 frames of 40,962 vertices", "past binary glTF's 4 GiB", "at most 2,619", "--sequence"])
    assert time.perf_counter() - t0 < 20 and not (tmp_path / "f.glb").exists()
    prepared = bake_module.prepare(bake_module.source_mesh("puff", (1.0, 1.0, 1.0)), 0.25)
    with pytest.raises(OutputError):
        bake_module.check_bake_size(prepared, 10_000, sequence=False)
    bake_module.check_bake_size(prepared, 10_000, sequence=True)  # one file a frame: no container limit
    monkeypatch.setattr(hostmem, "available_bytes", lambda: 1 << 30)
    with pytest.raises(DeviceLimitError, match=r"baking 5000 frames of 40,962 vertices needs about .* GB of memory at its peak"):
        bake_module.check_bake_size(prepared, 5000, sequence=True)


def _box_gltf(tmp_path, name: str, change) -> str:
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.gltf")
    doc = json.loads((tmp_path / "box.gltf").read_text())
    change(doc)
    (tmp_path / f"{name}.gltf").write_text(json.dumps(doc))
    return f"{name}.gltf"


@pytest.mark.parametrize(
    "name, change, contains",
    [
        ("meshes_object", lambda d: d.__setitem__("meshes", {"a": 1}), '"meshes" is not an array'),
        ("meshes_number", lambda d: d.__setitem__("meshes", [1]), "a mesh is not an object"),
        ("primitive_number", lambda d: d["meshes"][0].__setitem__("primitives", [7]), "a primitive is not an object"),
        (
            "draco",
            lambda d: d.__setitem__("extensionsRequired", ["KHR_draco_mesh_compression"]),
            "requires KHR_draco_mesh_compression, which is not supported",
        ),
        (
            "meshopt",
            lambda d: d.__setitem__("extensionsRequired", ["EXT_meshopt_compression"]),
            "requires EXT_meshopt_compression, which is not supported",
        ),
        ("flat_node", lambda d: d["nodes"][0].__setitem__("scale", [0, 1, 1]), "flattens its mesh"),
        ("nan_matrix", lambda d: d["nodes"][0].__setitem__("matrix", [float("nan")] * 16), "not finite"),
    ],
)
def test_meshes_odd_gltf_documents_are_one_line(tmp_path, name, change, contains):
    """glTF documents of the wrong shape, required extensions that change the geometry, and
    node transforms that flatten or are NaN: one line naming the problem, exit 2, and no
    warnings of the loader on stderr (before: AttributeError, LinAlgError, or silently drawn)."""
    path = _box_gltf(tmp_path, name, change)
    proc = cli("capture", "--preset", preset_with(tmp_path, f'path = "{path}"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png"))
    assert_one_line_error(proc, 2, [path, contains])


def test_meshes_json_nested_too_deeply_is_one_line(tmp_path):
    (tmp_path / "deep.gltf").write_text("[" * 200_000 + "]" * 200_000)
    proc = cli("capture", "--preset", preset_with(tmp_path, 'path = "deep.gltf"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png"))
    assert_one_line_error(proc, 2, ["deep.gltf", "nested too deeply"])


@pytest.mark.parametrize("coordinate", ["1e300", "1e39", "-4e38"])
def test_meshes_coordinates_beyond_float32_are_refused(tmp_path, coordinate):
    (tmp_path / "far.obj").write_text(f"v 0 0 0\nv {coordinate} 0 0\nv 0 1 0\nf 1 2 3\n")
    proc = cli("capture", "--preset", preset_with(tmp_path, 'path = "far.obj"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png"))
    assert_one_line_error(proc, 2, ["far.obj", "not finite numbers in float32"])
