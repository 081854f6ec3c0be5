"""Blender as a client (Debian's blender, headless): a baked glTF imports with its shape keys
and Blender's own looping (an NLA strip repeated) shows every frame, the last one too; a baked
fog volume (.vdb, z up) loads as a volume object with its density grid where the region is.
Skipped, with the reason, where Blender is not installed (CI installs it)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from support import cli
from support.meshes import played_frames

pytestmark = pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed (apt install blender)")

# Debian 12's Blender 3.4 glTF importer still names numpy.bool, which its numpy 1.24 no longer has
SCRIPT = r"""
import json, sys
import numpy
if not hasattr(numpy, "bool"):
    numpy.bool = bool
import math
import bpy
from mathutils import Vector

args = json.loads(sys.argv[sys.argv.index("--") + 1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = args["fps"]
out = {}
if "glb" in args:
    bpy.ops.import_scene.gltf(filepath=args["glb"])
    obj = [o for o in scene.objects if o.type == "MESH"][0]
    keys = obj.data.shape_keys
    ad = keys.animation_data
    act = ad.action
    out["keys"] = [k.name for k in keys.key_blocks]
    out["range"] = list(act.frame_range)
    # Blender's own loop: the action as an NLA strip, repeated
    strip = ad.nla_tracks.new().strips.new("loop", int(act.frame_range[0]), act)
    strip.repeat = 2.0
    ad.action = None
    frames = []
    for f in range(int(act.frame_range[0]), int(act.frame_range[0]) + args["show"]):
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        frames.append([list(v.co) for v in ev.data.vertices])
    out["frames"] = frames
if "vdb" in args:
    bpy.ops.object.volume_import(filepath=args["vdb"])
    vol = [o for o in scene.objects if o.type == "VOLUME"][0]
    vol.data.grids.load()
    out["grids"] = [g.name for g in vol.data.grids]
    out["bbox"] = [list(c) for c in vol.bound_box]
if "pano" in args:  # the panorama as the world's environment, rendered from Blender's own camera
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    scene.render.resolution_x, scene.render.resolution_y = args["size"]
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"  # sRGB, as vkclouds' 8-bit stills
    scene.view_settings.look = "None"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    world = bpy.data.worlds.new("clouds")
    scene.world = world
    world.use_nodes = True
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(args["pano"])
    world.node_tree.links.new(env.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    d = args["dir"]  # vkclouds' world; Blender's is (x, -z, y)
    cam.rotation_euler = Vector((d[0], -d[2], d[1])).to_track_quat("-Z", "Y").to_euler()
    cam.data.sensor_fit = "VERTICAL"
    cam.data.angle_y = math.radians(args["fov"])
    scene.render.filepath = args["render"]
    bpy.ops.render.render(write_still=True)
with open(args["out"], "w") as f:
    json.dump(out, f)
"""


def blender(tmp_path, **args) -> dict:
    script = tmp_path / "client.py"
    script.write_text(SCRIPT)
    args["out"] = str(tmp_path / "blender.json")
    proc = subprocess.run(
        ["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--", json.dumps(args)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads((tmp_path / "blender.json").read_text())


def test_blender_imports_the_shape_keys_and_loops_every_frame(tmp_path):
    frames, fps = 5, 24
    glb = tmp_path / "puff.glb"
    proc = cli("bake-mesh", "puff", "-o", glb, "--frames", frames, "--fps", fps, "--edge", "1.5", "--time", "2")
    assert proc.returncode == 0, proc.stderr
    got = blender(tmp_path, glb=str(glb), fps=fps, show=2 * frames)
    assert len(got["keys"]) == frames and got["range"][1] - got["range"][0] == frames  # the clip: N frames, not N - 1
    want = [p for p, _ in played_frames(glb, fps, frames)["shown"][:frames]]
    # Blender is z up: its (x, y, z) is glTF's (x, -z, y); its vertices are the file's, matched by position at frame 0
    shown = [np.asarray(f)[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0]) for f in got["frames"]]
    assert len(shown[0]) == len(want[0])
    order = np.lexsort(np.round(want[0], 4).T)
    mine = np.lexsort(np.round(shown[0], 4).T)
    assert np.abs(shown[0][mine] - want[0][order]).max() < 1e-4
    for f, pts in enumerate(shown):
        k = f % frames  # the second turn of the loop shows frame 0 again after the last
        err = np.abs(pts[mine] - want[k][order]).max()
        other = min(np.abs(pts[mine] - want[j][order]).max() for j in range(frames) if j != k)
        assert err < 1e-4 < other, (f, k, err, other)


def test_blender_loads_the_vdb_files_where_they_are(tmp_path):
    from vkclouds.vdb import openvdb_python

    try:
        openvdb_python()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"OpenVDB's Python module is missing: {exc}")
    vdb = tmp_path / "region.vdb"
    proc = cli("bake-volume", "-o", vdb, "--region", "-10,-40,-5,20,6,15", "--voxel", "0.5", "--up", "z")
    assert proc.returncode == 0, proc.stderr
    got = blender(tmp_path, vdb=str(vdb), fps=24)
    assert got["grids"] == ["density"]
    lo, hi = np.min(got["bbox"], 0), np.max(got["bbox"], 0)
    # Blender bounds the active voxels by OpenVDB's leaves (8 voxels: 4 m here); z up: (x, -z, y)
    region_lo, region_hi = np.array([-10.0, -15.0, -40.0]), np.array([20.0, 5.0, 6.0])
    assert np.all(lo >= region_lo - 4.0) and np.all(lo <= region_lo + 4.0), lo
    assert np.all(hi[:2] <= region_hi[:2] + 4.0) and np.all(hi[:2] >= region_hi[:2] - 4.0), hi
    assert region_lo[2] < hi[2] <= region_hi[2] + 4.0  # the cloud's top, under the box's
    # and the noise volume, a grid a channel
    noise = tmp_path / "worley.vdb"
    proc = cli("noise", "-o", noise, "--size", "32", "--cells", "2,4", "--supersample", "1", "--voxel", "0.25")
    assert proc.returncode == 0, proc.stderr
    got = blender(tmp_path, vdb=str(noise), fps=24)
    assert got["grids"] == ["density", "octave_1"]
    assert np.allclose(np.min(got["bbox"], 0), 0.125, atol=1e-4) and np.allclose(np.max(got["bbox"], 0), 7.875, atol=1e-4)


@pytest.mark.parametrize("ext", [".exr", ".hdr"])
def test_a_panorama_as_blenders_world_is_the_view_vkclouds_renders(tmp_path, ext):
    """An HDR panorama (--convention three: Blender's Environment Texture centres its +X, our
    +x, as three.js does) as the world's environment, rendered by Cycles from Blender's own camera,
    is the vkclouds still of that view: the sun, the clouds and the pillar where vkclouds draws
    them. The default convention (centre -z) is a quarter turn off: the control."""
    from PIL import Image

    from vkclouds.scene.camera import direction

    yaw, pitch, fov, size = -40.0, 5.0, 60.0, (160, 90)
    eye = ["--camera", "0,40,0"]
    proc = cli(
        "capture",
        "-o",
        tmp_path / "still.png",
        "--width",
        size[0],
        "--height",
        size[1],
        "--msaa",
        "4",
        *eye,
        "--yaw",
        yaw,
        "--pitch",
        pitch,
        "--fov",
        fov,
    )
    assert proc.returncode == 0, proc.stderr
    still = np.asarray(Image.open(tmp_path / "still.png").convert("RGB")).astype(int)
    got = {}
    for convention in ("three", "vulkan"):
        pano = tmp_path / f"pano_{convention}{ext}"
        proc = cli("capture", "--panorama", "--convention", convention, "-o", pano, "--width", "1024", "--msaa", "1", *eye)
        assert proc.returncode == 0, proc.stderr
        render = tmp_path / f"blender_{convention}.png"
        blender(tmp_path, pano=str(pano), dir=[float(v) for v in direction(yaw, pitch)], fov=fov, size=list(size), render=str(render), fps=24)
        got[convention] = np.abs(np.asarray(Image.open(render).convert("RGB")).astype(int) - still)
    assert got["three"].mean() < 4.0 and np.percentile(got["three"], 95) < 16, (got["three"].mean(), np.percentile(got["three"], 95))
    assert got["vulkan"].mean() > 3 * got["three"].mean() + 4, got["vulkan"].mean()
