"""Scene maths on the CPU: camera, Vulkan clip conventions, frustum, the plane mesh, layouts, config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import ROOT
from support.oracles import edge_levels, tess_vertex_bound

from vkclouds.config import Config, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.scene.camera import Camera, boxes_visible, frustum_planes
from vkclouds.scene.layouts import FRAME_DTYPE, FRAME_OFFSETS, displacement_bound, frame_params, frame_uniforms
from vkclouds.scene.plane import build_plane, plane_half, snap_origin


def test_projection_follows_vulkan_conventions():
    cam = Camera((1.0, 5.0, 2.0), yaw=30.0, pitch=-10.0, fov=60.0, near=0.5, far=100.0)
    w, h = 640, 360
    ahead = cam.pos + 10 * cam.forward
    px = cam.project(ahead, w, h)
    assert abs(px[0] - w / 2) < 1e-6 and abs(px[1] - h / 2) < 1e-6  # the view centre
    r, u, f = cam.basis()
    above = cam.project(ahead + u, w, h)
    right = cam.project(ahead + r, w, h)
    assert above[1] < h / 2 and right[0] > w / 2  # y grows downwards, x to the right
    assert abs(cam.project(cam.pos + cam.near * f, w, h)[2]) < 1e-9  # depth 0 at near
    assert abs(cam.project(cam.pos + cam.far * f, w, h)[2] - 1) < 1e-9  # and 1 at far
    # focal length: a 1 m object 10 m away spans focal_px / 10 pixels
    span = np.linalg.norm(cam.project(ahead + u * 0.5, w, h)[:2] - cam.project(ahead - u * 0.5, w, h)[:2])
    assert abs(span - cam.focal_px(h) / 10) < 1e-6


def test_look_at_and_yaw_pitch_agree():
    from vkclouds.config import CameraConfig

    a = Camera.from_config(CameraConfig(position=(0, 10, 0), look_at=(10, 10, -10)))
    assert abs(a.yaw - 45) < 1e-9 and abs(a.pitch) < 1e-9
    b = Camera.from_config(CameraConfig(position=(0, 10, 0), look_at=None, yaw=45, pitch=0))
    np.testing.assert_allclose(a.view(), b.view(), atol=1e-12)


def test_frustum_planes_and_box_test():
    cam = Camera((0.0, 10.0, 0.0), 0.0, -20.0)
    planes = frustum_planes(cam.view_projection(16 / 9))
    inside = cam.pos + 20 * cam.forward
    behind = cam.pos - 20 * cam.forward
    lo = np.array([inside - 0.5, behind - 0.5])
    hi = lo + 1
    assert list(boxes_visible(planes, lo, hi)) == [True, False]
    # a box straddling the left plane is kept
    r, _, _ = cam.basis()
    edge = inside + r * (-20 * math.tan(math.radians(30)) * 16 / 9)
    assert boxes_visible(planes, (edge - 2)[None], (edge + 2)[None])[0]


def test_snap_goes_down_to_the_next_levels_cell_size():
    assert snap_origin(1.99, -0.01) == (0, -2)  # level 0 (1 m cells): multiples of 2 m, rounded down
    assert snap_origin(2.0, -2.0) == (2, -2)
    assert snap_origin(7.9, 8.1, level=2) == (0, 8)  # level 2 (4 m cells): multiples of 8 m
    assert snap_origin(-0.5, 100.0, level=3) == (-16, 96)
    # 4 m rings: the plane snaps to the first ring's 4 m, ring l (4 x 2^(l-1) m cells) to twice its cell
    assert snap_origin(3.99, -0.01, ring_cell=4) == (0, -4)
    assert snap_origin(7.9, 8.1, level=1, ring_cell=4) == (0, 8)
    assert snap_origin(-0.5, 100.0, level=2, ring_cell=4) == (-16, 96)


def test_the_plane_half_is_a_multiple_of_the_first_rings_cell():
    assert [plane_half(r) for r in (10, 19, 32, 33)] == [10, 20, 32, 34]
    assert [plane_half(r, 4) for r in (10, 19, 32, 33)] == [20, 20, 32, 36]  # and at least 20 m


def test_plane_mesh_is_a_square_of_unit_patches_in_chunks():
    mesh = build_plane(19.0, chunk=4)  # rounded up to an even half side: 20 m
    mins = mesh.patch_min
    assert mesh.patches == 40 * 40
    assert mins.min() == -20 and mins.max() == 19
    c = mesh.corners.reshape(-1, 4, 2)
    np.testing.assert_array_equal(c[:, 2] - c[:, 0], np.ones((mesh.patches, 2)))  # 1 x 1 m
    assert mesh.chunk_count.sum() == mesh.patches and np.all(mesh.chunk_count <= 16)
    # the lattice indices reproduce the corners
    np.testing.assert_array_equal(mesh.lattice[mesh.corner_index].reshape(-1, 2), mesh.corners)
    assert mesh.corner_index.dtype == np.uint32 and mesh.corner_index.shape == (mesh.patches, 4)


def test_far_patches_have_level_one_on_every_edge():
    mesh = build_plane(60.0)
    eye = (0.0, 13.0, 0.0)
    far = edge_levels(mesh.patch_min, (0, 0), 0.0, eye, focal_px=623.5, edge_px=28.0).max(axis=1) < 0.9
    d = np.hypot(mesh.patch_min[:, 0] + 0.5, mesh.patch_min[:, 1] + 0.5)
    # level 1 below 623.5 / 28 * 0.9 ~ 20 m from the eye: near patches are the close ones
    assert far.any() and (~far).any()
    assert d[~far].max() < d[far].min() + 2.0
    # the raw level of every edge (its midpoint's distance, as glsl/clouds.tesc) is below 0.9
    x, z = mesh.patch_min[far, 0].astype(float), mesh.patch_min[far, 1].astype(float)
    for mx, mz in ((x + 0.5, z), (x + 1, z + 0.5), (x + 0.5, z + 1), (x, z + 0.5)):
        assert np.all(623.5 / np.sqrt(mx**2 + 13**2 + mz**2) / 28.0 < 0.9)


def _spirv_block_offsets(code: bytes, block: str) -> dict[str, int]:
    """Member name -> Offset decoration of the struct named ``block`` in a SPIR-V module (what
    glslang laid out, independently of our numpy layout)."""
    import struct

    words = struct.unpack(f"<{len(code) // 4}I", code)
    names, members, offsets = {}, {}, {}
    i = 5
    while i < len(words):
        op, n = words[i] & 0xFFFF, words[i] >> 16
        args = words[i + 1 : i + n]
        text = lambda ws: bytes(b for w in ws for b in w.to_bytes(4, "little")).split(b"\0")[0].decode()  # noqa: E731
        if op == 5:  # OpName
            names[args[0]] = text(args[1:])
        elif op == 6:  # OpMemberName
            members[(args[0], args[1])] = text(args[2:])
        elif op == 72 and args[2] == 35:  # OpMemberDecorate ... Offset
            offsets[(args[0], args[1])] = args[3]
        i += n
    sid = next(k for k, v in names.items() if v == block)
    return {members[(sid, m)]: off for (s_, m), off in sorted(offsets.items()) if s_ == sid}


@pytest.mark.parametrize("module", ["clouds.frag.spv", "clouds.tesc.spv", "background.frag.spv", "sky.frag.spv"])
def test_frame_uniform_layout_matches_the_compiled_shaders(module):
    """FRAME_DTYPE's offsets are those glslang gave the Frame block in the committed SPIR-V, and
    frame.glsl's block is the one generated from FRAME_MEMBERS."""

    from vkclouds.scene.layouts import FRAME_MEMBERS, with_frame_block

    root = ROOT
    got = _spirv_block_offsets((root / "spirv" / module).read_bytes(), "Frame")
    assert list(got) == [m.name for m in FRAME_MEMBERS] == list(FRAME_DTYPE.names)
    assert got == FRAME_OFFSETS
    assert all(FRAME_DTYPE.fields[name][1] == off for name, off in got.items())
    src = (root / "glsl" / "include" / "frame.glsl").read_text()
    assert with_frame_block(src) == src
    assert FRAME_DTYPE.itemsize % 16 == 0 and FRAME_DTYPE.itemsize >= max(got.values()) + 4


def test_displacement_bound_uses_the_measured_spread():
    c = Config().clouds
    full = displacement_bound(c)
    layers = sum(c.displacement * lay.weight / lay.tiling for lay in c.layers)
    assert full == pytest.approx(layers + c.formations)  # the formations' field is clamped to their depth
    assert displacement_bound(c, 0.3) == pytest.approx(0.3 * layers + c.formations)


def test_set_overrides_and_errors():
    cfg = apply_overrides(Config(), ["clouds.displacement=4", "camera.position=1,2,3", "clouds.layers=1:1,2:0.5,4:0.25", "render.msaa=1"])
    assert cfg.clouds.displacement == 4.0 and cfg.camera.position == (1.0, 2.0, 3.0)
    assert [(lay.tiling, lay.weight) for lay in cfg.clouds.layers] == [(1.0, 1.0), (2.0, 0.5), (4.0, 0.25)]
    with pytest.raises(ConfigError, match="unknown key 'clouds.displacment'; did you mean clouds.displacement"):
        apply_overrides(Config(), ["clouds.displacment=3"])
    with pytest.raises(ConfigError, match="not a valid 3 comma-separated numbers"):
        apply_overrides(Config(), ["camera.position=1,2"])
    with pytest.raises(ConfigError, match="key=value"):
        apply_overrides(Config(), ["clouds.displacement"])
    with pytest.raises(ConfigError, match="clouds.displacement must be a number from 0 to 100"):
        apply_overrides(Config(), ["clouds.displacement=-1"]).validate()
    with pytest.raises(ConfigError, match="render.msaa must be 1 or 4"):
        apply_overrides(Config(), ["render.msaa=2"]).validate()


def test_tessellated_vertex_bound_of_a_patch():
    levels = np.array([[1, 1, 1, 1], [64, 3, 3, 3], [4.2, 1, 1, 1], [100, 1, 1, 1]], float)
    bound = tess_vertex_bound(levels, 64.0)
    assert list(bound) == [9, 67**2, 49, 67**2]  # levels 1, 65 (odd), 5, clamped 65


@pytest.mark.parametrize("mirrored", [False, True])
def test_the_uniforms_are_filled_from_the_frames_decisions(mirrored):
    """prepare decides first (layouts.frame_params: levels, displacement bound, mirrored axes,
    focal length, frustum, the layers' feature sizes) and fills the uniforms from that; nothing
    reads its decisions back out of the uniform array. A cube-map face's axes are mirrored."""
    c = apply_overrides(Config(), ["clouds.far_radius=4000", "clouds.formations=30"]).validate()
    axes = ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)) if mirrored else None  # (+X's face: right is -z)
    cam = Camera((3.0, 40.0, -7.0), 20.0, -10.0, fov=90.0 if mirrored else 60.0, axes=axes)
    params = frame_params(c.clouds, c.noise.cells[0], cam, 320, 200, 0.7)
    u = frame_uniforms(c, cam, None, 0.79, 64.0, 320, 200, 0.7, params)
    assert params.mirrored is mirrored and float(u["mirrored"]) == float(mirrored)
    assert int(u["level_count"]) == params.level_count > 1
    assert float(u["displacement_bound"]) == pytest.approx(params.displacement_bound, rel=1e-6)
    assert params.displacement_bound == pytest.approx(displacement_bound(c.clouds, 0.7))
    assert float(u["focal_px"]) == pytest.approx(params.focal_px, rel=1e-6)
    assert np.allclose(u["frustum"], np.array(params.frustum), rtol=1e-6, atol=1e-4)
    assert np.allclose(u["layers"][: len(params.features), 3], params.features, rtol=1e-6)
    assert frame_uniforms(c, cam, None, 0.79, 64.0, 320, 200, 0.7).tobytes() == u.tobytes()  # (the same decisions when not given)
