"""World meshes: glTF/OBJ files and the cloud shapes as objects, the cloud material on them
(welded, so no seam opens), the sea meeting them, culling, the bake for engines, bad input."""

from __future__ import annotations

import json
import math
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli
from oracles import tiled

from vkclouds.config import Config, WorldObject, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.gpu.commands import PipelineStatistics
from vkclouds.meshfiles import MAX_TRIANGLES, Mesh, count_triangles, load_mesh_file
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera
from vkclouds.scene.meshes import is_watertight, weld

W, H = 160, 120
HIGH = 120.0  # objects float this far above the sea: behind them is sky


# ------------------------------------------------------------------ meshes with seams


def split_cube() -> Mesh:
    """A unit cube as files have it: 24 vertices, each face with its own normals (and UVs):
    every corner is three copies of one position."""
    pos, nrm, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.roll(n, 1) if sign > 0 else np.roll(n, 2), np.roll(n, 2) if sign > 0 else np.roll(n, 1)
            u, v = np.abs(u), np.abs(v)
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append(0.5 * (n + a * u + b * v))
                nrm.append(n)
            quad = [base, base + 1, base + 2, base + 3]
            tri = [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
            if np.dot(np.cross(u, v), n) < 0:
                tri = [t[::-1] for t in tri]
            faces += tri
    return Mesh(np.array(pos), np.array(faces), np.array(nrm))


def seamed_sphere(rings: int = 12, segments: int = 24) -> Mesh:
    """A UV sphere as exporters write it: the seam column repeated (u = 0 and u = 1) and one pole
    vertex a segment, normals from the centre."""
    pos, faces = [], []
    for i in range(rings + 1):
        for j in range(segments + 1):
            th, ph = math.pi * i / rings, 2 * math.pi * (j % segments) / segments
            pos.append([0.5 * math.sin(th) * math.cos(ph), 0.5 * math.cos(th), 0.5 * math.sin(th) * math.sin(ph)])

    def at(i, j):
        return i * (segments + 1) + j

    for i in range(rings):
        for j in range(segments):
            a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
            if i > 0:
                faces.append((a, d, c))
            if i < rings - 1:
                faces.append((a, c, b))
    p = np.array(pos)
    f = np.array(faces)
    # outward winding
    cen = p[f].mean(axis=1)
    nrm_f = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    flip = np.einsum("ij,ij->i", nrm_f, cen) < 0
    f[flip] = f[flip][:, ::-1]
    return Mesh(p, f, p / np.linalg.norm(p, axis=1, keepdims=True))


def write_glb(path, mesh: Mesh) -> None:
    import trimesh

    m = trimesh.Trimesh(mesh.positions, mesh.faces, vertex_normals=mesh.normals, process=False)
    path.write_bytes(m.export(file_type="glb"))


def scene_cfg(objects, *sets, w=W, h=H):
    base = Config(objects=tuple(objects))
    # (the seed's carpet under the meshes: the sea at the plane where they stand)
    sea = ["clouds.formations=0"]
    return apply_overrides(base, [f"render.width={w}", f"render.height={h}", "render.msaa=1", "background.enabled=false", *sea, *sets]).validate()


def cameras_around(centre, size):
    """12 cameras: 4 azimuths (and a little above and below) at 3 distances, each looking at ``centre``."""
    out = []
    for k, dist in enumerate((1.6 * size, 3.5 * size, 9.0 * size)):
        for a in range(4):
            az = math.radians(90 * a + 30 * k)
            y = centre[1] + (0.35 if a % 2 else -0.35) * dist
            out.append(((centre[0] + dist * math.sin(az), y, centre[2] + dist * math.cos(az)), centre))
    return out


def enclosed_background(obj: np.ndarray) -> int:
    """Pixels that are not the object but that the object surrounds (flooded from the border
    over non-object pixels, 4-connected): light through a crack."""
    free = ~obj
    reach = np.zeros_like(free)
    reach[0, :], reach[-1, :], reach[:, 0], reach[:, -1] = free[0, :], free[-1, :], free[:, 0], free[:, -1]
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if np.array_equal(grown, reach):
            return int((free & ~reach).sum())
        reach = grown


def view_rays(c) -> np.ndarray:
    cam = Camera.from_config(c.camera)
    r, up, f = (np.asarray(v, np.float64) for v in cam.basis())
    focal = cam.focal_px(c.render.height)
    xs = np.arange(c.render.width) + 0.5 - c.render.width / 2
    ys = np.arange(c.render.height) + 0.5 - c.render.height / 2
    d = f[None, None] * focal + xs[None, :, None] * r[None, None] - ys[:, None, None] * up[None, None]
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def seam_leaks(ctx, obj: WorldObject, size: float, centre=None) -> list[tuple[int, int, int]]:
    """For each of 12 cameras: (object pixels, pixels whose surface faces away from the camera,
    enclosed background pixels). On a closed surface seen from outside, a pixel facing away is
    the inside seen through a crack (or a fold), and background it encloses is sky through one."""
    centre = np.asarray(obj.position if centre is None else centre, np.float64)
    out = []
    first = scene_cfg([obj], f"camera.position={centre[0]},{centre[1]},{centre[2] + 3 * size}", f"camera.look_at={centre[0]},{centre[1]},{centre[2]}")
    s = Scene.open(ctx, first)
    try:
        for eye, at in cameras_around(centre, size):
            c = apply_overrides(first, [f"camera.position={eye[0]},{eye[1]},{eye[2]}", f"camera.look_at={at[0]},{at[1]},{at[2]}"]).validate()
            a = s.render_aovs(c, ("normal", "mask"))
            mine = a["mask"][..., 2] > 0.5
            facing = np.einsum("hwc,hwc->hw", a["normal"], view_rays(c))  # > 0: facing away
            out.append((int(mine.sum()), int((mine & (facing > 1e-3)).sum()), enclosed_background(mine)))
    finally:
        s.close()
    return out


def placed_file_object(tmp_path, name, mesh, **kw) -> WorldObject:
    path = tmp_path / name
    write_glb(path, mesh)
    return WorldObject(kind="mesh", path=str(path), material="cloud", **kw)


# ------------------------------------------------------------------ loading and welding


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


# ------------------------------------------------------------------ seamless displacement


@pytest.mark.parametrize("shape", ["cube", "sphere"])
def test_no_seam_opens_from_twelve_cameras(ctx, tmp_path, shape):
    """A cube with split normals and a UV-seamed sphere, displaced by the cloud material: from
    12 cameras around each (three distances), no sky shows through any seam, and on the sphere
    no pixel shows the inside. The same cube displaced along its file's own normals (normals =
    "mesh") gapes along its edges: sky through them, and the inside seen more than three times
    as often. (The welded cube's few pixels facing away are folds, not gaps: displacing towards
    the inside of a sharp convex edge along its fanned normals turns a sliver over.)"""
    size = 14.0
    mesh = split_cube() if shape == "cube" else seamed_sphere()
    kw = dict(position=(0.0, HIGH, 0.0), scale=(size, size, size), displacement=0.35)
    welded = seam_leaks(ctx, placed_file_object(tmp_path, f"{shape}.glb", mesh, **kw), size)
    for i, (n, away, holes) in enumerate(welded):
        assert n > 40, (i, welded)
        assert holes == 0, (i, welded)
        if shape == "sphere":
            assert away == 0, (i, welded)
    if shape == "cube":  # the control: split along the faces' own normals, the edges gape
        split = seam_leaks(ctx, placed_file_object(tmp_path, "split.glb", mesh, normals="mesh", **kw), size)
        assert sum(h for _, _, h in split) > 0, split
        assert sum(a for _, a, _ in split) > 3 * sum(a for _, a, _ in welded), (split, welded)


def test_every_copy_of_a_seam_vertex_moves_to_the_same_point(ctx):
    """The GPU's displacement (the bake's compute path, the function the tessellated and direct
    pipelines draw with) of every copy of the split cube's corners and the seamed sphere's seam:
    with the welded frame the largest gap between the copies of one point is exactly 0; along
    the file's own normals the copies part."""
    from vkclouds import bake
    from vkclouds.presets import load_preset
    from vkclouds.scene.meshes import placed, split_long_edges, vertex_spacing

    cfg = load_preset("default")
    for mesh in (split_cube(), seamed_sphere()):
        m = placed(mesh, (14.0, 14.0, 14.0), (0.0, 0.0, 0.0), (3.0, 1.0, -2.0))
        # split as the bake splits (copies stay copies: each face's edges are its own), so the
        # edges carry the noise; then the copies of each point, and its welded frame
        pos, tri, nrm = split_long_edges(m.positions, m.faces, 0.6, 10**6, m.normals)
        m = Mesh(pos, tri, nrm)
        w = weld(m)
        spacing = vertex_spacing(w.positions, w.faces)[w.source]
        gaps = {}
        for frame in ("welded", "file"):
            normals = w.normals[w.source] if frame == "welded" else m.normals
            prepared = bake.Prepared(m.positions, normals, m.faces, False, 1.0, spacing)
            moved = bake.bake(prepared, cfg, [1.25], ctx=ctx).positions[0].astype(np.float64)
            gap = 0.0
            for v in range(len(w.positions)):
                copies = moved[w.source == v]
                gap = max(gap, float(np.max(np.ptp(copies, axis=0))))
            gaps[frame] = gap
        assert gaps["welded"] == 0.0, gaps
        if mesh.positions.shape[0] == 24:  # the cube: its edges' copies part
            assert gaps["file"] > 0.1, gaps


def test_a_box_of_the_cloud_material_is_displaced_and_closed(ctx):
    obj = WorldObject(kind="box", position=(0.0, HIGH - 6.0, 0.0), size=(12.0, 12.0, 12.0), material="cloud", displacement=0.35)
    leaks = seam_leaks(ctx, obj, 12.0, centre=(0.0, HIGH, 0.0))
    assert all(n > 40 and h == 0 for n, _, h in leaks), leaks


def test_the_cloud_material_moves_the_surface_and_solid_does_not(ctx):
    """The depth of a cloud puff differs from the undisplaced (solid) one by the displacement;
    its silhouette grows and shrinks with it."""
    look = ["camera.position=0,120,40", "camera.look_at=0,120,0"]
    depths, masks = {}, {}
    for material in ("solid", "cloud"):
        o = WorldObject(kind="puff", position=(0.0, HIGH - 8.0, 0.0), size=(20.0, 20.0, 20.0), material=material)
        c = scene_cfg([o], *look)
        s = Scene.open(ctx, c)
        try:
            a = s.render_aovs(c, ("depth", "mask"))
            depths[material], masks[material] = a["depth"], a["mask"][..., 2] > 0.5
        finally:
            s.close()
    both = masks["solid"] & masks["cloud"]
    moved = np.abs(depths["solid"][both] - depths["cloud"][both])
    assert np.median(moved) > 0.3 and moved.max() < 20.0, (np.median(moved), moved.max())
    assert (masks["solid"] != masks["cloud"]).sum() > 0.02 * masks["solid"].sum()  # the silhouette moved


# ------------------------------------------------------------------ the sea meets them


def test_a_puff_in_the_sea_blends_into_it_at_its_waterline(ctx):
    """Where a puff sinks into the sea, the colour steps across the boundary between their
    pixels; with the blend band (fog.band) it is far smaller than without it."""
    o = WorldObject(kind="puff", position=(0.0, -6.0, -40.0), size=(30.0, 22.0, 30.0), material="cloud")
    steps = {}
    for band in (0.01, 6.0):
        c = scene_cfg([o], "camera.position=0,10,0", "camera.look_at=0,4,-40", f"fog.band={band}", w=320, h=240)
        s = Scene.open(ctx, c)
        try:
            img = s.render(c)[..., :3].astype(float)
            mask = s.render_aovs(c, ("mask",))["mask"]
        finally:
            s.close()
        obj, sea = mask[..., 2] > 0.99, mask[..., 0] > 0.99
        # vertical neighbours, one of the puff and one of the sea: the waterline
        a, b = obj[:-1] & sea[1:], sea[:-1] & obj[1:]
        diff = np.concatenate([np.abs(img[:-1][a] - img[1:][a]).mean(1), np.abs(img[:-1][b] - img[1:][b]).mean(1)])
        assert len(diff) > 40, len(diff)
        steps[band] = float(np.median(diff))
    assert steps[6.0] < 0.75 * steps[0.01], steps


def test_patches_outside_the_view_are_culled_before_tessellation(ctx):
    """A cloud mesh behind the camera adds no tessellation-evaluation invocations; the same mesh
    in view adds many (a 1-pixel edge target: the finest level, tessellated)."""
    look = ["camera.position=0,20,0", "camera.look_at=0,10,-50", "clouds.edge_px=1"]
    stats = PipelineStatistics(ctx)
    counts = {}
    try:
        for where, z in (("none", None), ("behind", 60.0), ("ahead", -50.0)):
            objects = [] if z is None else [WorldObject(kind="puff", position=(0.0, 0.0, z), size=(20.0, 16.0, 20.0), material="cloud")]
            c = scene_cfg(objects, *look)
            s = Scene.open(ctx, c)
            try:
                s.render(c, stats=stats)
                counts[where] = stats.results()["tess_eval_invocations"]
            finally:
                s.close()
    finally:
        stats.close()
    assert counts["behind"] == counts["none"], counts
    assert counts["ahead"] > counts["none"] + 5000, counts


def test_far_objects_take_coarser_levels_untessellated(ctx):
    """The level of detail falls with distance: the nearest puff is drawn finest, the farthest
    from a coarse level, untessellated; its triangles project to at most clouds.edge_px."""
    objects = [WorldObject(kind="puff", position=(0.0, 0.0, -z), size=(16.0, 12.0, 16.0), material="cloud") for z in (30.0, 120.0, 600.0)]
    c = scene_cfg(objects, "camera.position=0,10,0", "camera.look_at=0,5,-60", "camera.far=3000", w=320, h=180)
    s = Scene.open(ctx, c)
    try:
        frame = s.prepare(c)
        parts = s.renderer.objects.cloud_parts
    finally:
        s.close()
    chosen = {i: (k, t) for i, k, t in frame.mesh_tessellated}
    assert [i for i, _, _ in frame.mesh_tessellated] == [0, 1, 2]  # nearest first
    assert chosen[0][0] < chosen[2][0] and chosen[2][1] in ("direct", "vertex")
    assert parts[2].lods[chosen[2][0]][1] < parts[2].lods[0][1] / 8  # far fewer triangles
    u = frame.uniforms
    longest = parts[2].lods[chosen[2][0]][2]
    near = math.dist(parts[2].centre, c.camera.position) - parts[2].radius
    assert longest * float(u["focal_px"]) / near <= float(u["edge_px"]) + 1e-6


def test_the_islands_preset_draws_its_puffs_over_the_sea(ctx):
    from vkclouds.presets import load_preset

    base = load_preset("islands")
    clouds = [o for o in base.objects if o.material == "cloud"]
    assert sum(o.kind == "puff" for o in clouds) == 20 and any(o.kind == "island" for o in clouds)
    c = apply_overrides(base, ["render.width=320", "render.height=180", "render.msaa=1"]).validate()
    s = Scene.open(ctx, c)
    try:
        mask = s.render_aovs(c, ("mask",))["mask"]
    finally:
        s.close()
    assert 0.05 < (mask[..., 2] > 0.5).mean() < 0.5 and (mask[..., 0] > 0.5).mean() > 0.2


# ------------------------------------------------------------------ the bake


def _trilinear(texels, c):
    """glsl/include/mesh.glsl's noise_exact: the exact trilinear filter of ``texels`` [z, y, x]
    at volume coordinates ``c`` (..., 3: x, y, z), wrapped."""
    sz, sy, sx = texels.shape
    size = np.array([sx, sy, sz], np.float64)
    t = (c - np.floor(c)) * size - 0.5
    lo = np.floor(t)
    f = t - lo
    i0 = (lo.astype(np.int64) + size.astype(np.int64)) % size.astype(np.int64)
    i1 = (i0 + 1) % size.astype(np.int64)
    val = np.zeros(c.shape[:-1])
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                ix = i1[..., 0] if dx else i0[..., 0]
                iy = i1[..., 1] if dy else i0[..., 1]
                iz = i1[..., 2] if dz else i0[..., 2]
                wgt = (f[..., 0] if dx else 1 - f[..., 0]) * (f[..., 1] if dy else 1 - f[..., 1]) * (f[..., 2] if dz else 1 - f[..., 2])
                val += wgt * texels[iz, iy, ix]
    return val


def reference_displacement(points, normals, share, spacing, u, texels, layers, aperiodic=False):
    """glsl/include/mesh.glsl's displacement, in numpy (float64): an exact trilinear filter of
    the volume's first channel at each layer's coordinate, hex-tiled in its x, z with
    ``aperiodic`` (tests/oracles.py: tiled)."""
    h = np.zeros(len(points))
    tiling, scroll = np.asarray(u["tiling"], np.float64), np.asarray(u["scroll"], np.float64)
    for i in range(layers):
        layer, warp = np.asarray(u["layers"][i], np.float64), np.asarray(u["layer_warp"][i], np.float64)
        k = layer[0]
        q = points[:, [0, 2]] * (0.01 * tiling[[0, 2]] * k)
        y = points[:, 1] * 0.01 * tiling[1] * k
        c = np.stack([warp[0] * q[:, 0] - warp[1] * q[:, 1] + warp[2], y, warp[1] * q[:, 0] + warp[0] * q[:, 1] + warp[3]], 1)
        c = c + float(u["time"]) * scroll
        val = tiled(
            lambda at, c=c: _trilinear(texels, np.stack([at[..., 0], c[:, 1], at[..., 1]], -1)),
            c[:, [0, 2]],
            i,
            float(u["noise_mean"]),
            aperiodic,
        )
        ratio = layer[3] / np.maximum(spacing, 1e-6)
        x = np.clip((ratio - 1.5) / 1.5, 0, 1)
        weight = x * x * (3 - 2 * x)
        h += (val - float(u["noise_mean"])) * weight * layer[1] / layer[0]
    return points + normals * (h * share)[:, None]


@pytest.mark.parametrize("aperiodic", [False, True], ids=["periodic", "aperiodic"])
def test_the_bake_is_the_gpu_displacement_and_loads_in_engines_libraries(ctx, tmp_path, aperiodic):
    import pygltflib
    import trimesh

    from vkclouds import bake
    from vkclouds.presets import load_preset
    from vkclouds.scene.layouts import frame_uniforms
    from vkclouds.scene.meshes import vertex_spacing
    from vkclouds.worley.volume import generate, sea_texels

    cfg = apply_overrides(load_preset("default"), [f"clouds.aperiodic={str(aperiodic).lower()}"]).validate()
    prepared = bake.prepare(bake.source_mesh("puff", (1.0, 1.0, 1.0)), 0.5)
    baked = bake.bake(prepared, cfg, [0.0, 1.5], share=0.8, ctx=ctx)
    out = tmp_path / "puff.glb"
    bake.write_baked(baked, str(out))
    # the reference, from the same volume and frame uniforms
    volume = generate(ctx, cfg.noise)
    texels = sea_texels(volume)[..., 0].astype(np.float32).astype(np.float64)
    small = apply_overrides(cfg, ["render.width=16", "render.height=16", "render.msaa=1"]).validate()
    spacing = vertex_spacing(prepared.positions, prepared.faces)
    for k, t in enumerate((0.0, 1.5)):
        frame_cfg = apply_overrides(small, [f"render.time={t}"]).validate()
        u = frame_uniforms(
            frame_cfg,
            Camera.from_config(frame_cfg.camera),
            (0, 0),
            volume.means[0],
            float(ctx.limits.maxTessellationGenerationLevel),
            16,
            16,
            volume.spread(0),
        )
        want = reference_displacement(
            prepared.positions.astype(np.float32).astype(np.float64),
            prepared.normals.astype(np.float32).astype(np.float64),
            0.8,
            spacing.astype(np.float32),
            u,
            texels,
            len(cfg.clouds.layers),
            aperiodic,
        )
        err = np.abs(baked.positions[k] - want).max()
        assert err < 1e-4, err
        if aperiodic:  # (and the hexagons do move it: not the periodic lookup)
            periodic = reference_displacement(
                prepared.positions.astype(np.float64), prepared.normals.astype(np.float64), 0.8, spacing.astype(np.float32), u, texels, 2
            )
            assert np.abs(periodic - want).max() > 0.05
        assert np.abs(baked.positions[k] - prepared.positions).max() > 1.0  # it did move
    assert np.abs(baked.positions[1] - baked.positions[0]).max() > 0.05  # and moves with time
    # the file: trimesh and pygltflib read it, it is closed as its input was
    m = trimesh.load(out, force="mesh")
    assert m.is_watertight and len(m.faces) == len(prepared.faces)
    assert np.abs(np.asarray(m.vertices) - baked.positions[0]).max() < 1e-5 or np.allclose(
        np.sort(np.asarray(m.vertices), 0), np.sort(baked.positions[0], 0), atol=1e-5
    )
    g = pygltflib.GLTF2().load(str(out))
    prim = g.meshes[0].primitives[0]
    assert prim.attributes.NORMAL is not None and prim.attributes.COLOR_0 is not None and len(prim.targets) == 1
    assert g.animations[0].channels[0].target.path == "weights"
    occ = baked.occlusion[0]
    assert 0.2 < occ.min() < occ.max() <= 1.0


def test_bake_mesh_cli_writes_a_sequence_and_says_what_an_open_mesh_is(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    lid = box.face_normals[:, 1] > 0.5
    trimesh.Trimesh(box.vertices, box.faces[~lid], process=False).export(tmp_path / "open.obj")  # an open box: no lid
    proc = run_cli("bake-mesh", str(tmp_path / "open.obj"), "-o", str(tmp_path / "open.glb"), "--scale", "10", "--edge", "1")
    assert proc.returncode == 0, proc.stderr
    assert "not watertight (as its input)" in proc.stdout
    proc = run_cli("bake-mesh", "torus", "-o", str(tmp_path / "t_%02d.glb"), "--frames", "3", "--sequence", "--edge", "1")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.glob("t_*.glb")) == ["t_00.glb", "t_01.glb", "t_02.glb"]
    assert "watertight" in proc.stdout and "not watertight" not in proc.stdout


# ------------------------------------------------------------------ bad input


def preset_with(tmp_path, obj: str) -> str:
    path = tmp_path / "scene.toml"
    path.write_text(f'[[objects]]\nkind = "mesh"\nmaterial = "cloud"\n{obj}\n')
    return str(path)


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
    proc = run_cli("capture", "--preset", preset, "--width", "32", "--height", "32", "-o", str(tmp_path / "out.png"))
    assert_one_line_error(proc, 2, contains=contains)
    assert not (tmp_path / "out.png").exists()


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
    proc = run_cli("bake-mesh", str(tmp_path / "many.glb"), "-o", str(tmp_path / "out.glb"))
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
        proc = run_cli("capture", "--preset", preset, "--width", "32", "--height", "32", "-o", str(tmp_path / "out.png"))
    else:
        proc = run_cli("bake-mesh", str(tmp_path / f"{case}.obj"), "-o", str(tmp_path / "out.glb"))
    if case == "zero":  # trimesh reads index 0 of a one-based OBJ as no triangle, or as a vanished one
        assert_one_line_error(proc, 2, [f"{case}.obj", "no triangles"])
    else:
        assert_one_line_error(proc, 2, [f"{case}.obj", "it holds no triangles", "no area"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("out")]


def test_meshes_vanishing_triangles_fail_the_api_before_the_gpu(tmp_path, monkeypatch):
    import vkclouds
    from vkclouds.gpu import context

    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    monkeypatch.setattr(context.Context, "__init__", lambda *a, **k: pytest.fail("a Vulkan context was opened"))
    with pytest.raises(ConfigError, match="it holds no triangles"):
        vkclouds.render(preset=preset_with(tmp_path, 'path = "flat.obj"'), width=32, height=18)


@pytest.mark.parametrize("scale", ["0", "0,1,1", "nan", "abc", "1e5", "1,2", "inf,1,1", "1e-5"])
def test_bake_mesh_scale_is_one_rule_and_one_line(tmp_path, scale):
    """--scale: one factor or three, each finite from 1e-4 to 1e4 in size; one message for both
    forms (before: an internal ArgumentTypeError, or IndexError/NaN after the work for 0)."""
    proc = run_cli("bake-mesh", "puff", f"--scale={scale}", "-o", str(tmp_path / "out.glb"))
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
    proc = (
        run_cli("bake-mesh", "puff", "--frames", "2", *args, cwd=tmp_path)
        if "--frames" not in args
        else run_cli("bake-mesh", "puff", *args, cwd=tmp_path)
    )
    assert_one_line_error(proc, 2, contains)
    assert time.perf_counter() - t0 < 8
    assert not list(tmp_path.glob("*.glb"))


def test_bake_mesh_estimates_size_and_memory_before_the_work(tmp_path, monkeypatch):
    """10,000 frames of the default puff would make a 9 GB .glb: refused first, with the number
    of frames one file can hold; what the host cannot hold is refused with the figure."""
    from vkclouds import bake as bake_module
    from vkclouds import hostmem
    from vkclouds.errors import DeviceLimitError, OutputError

    t0 = time.perf_counter()
    proc = run_cli("bake-mesh", "puff", "--frames", "10000", "-o", str(tmp_path / "f.glb"))
    assert_one_line_error(proc, 2, ["10000 frames of 40,962 vertices", "past binary glTF's 4 GiB", "at most 4,3", "--sequence"])
    assert time.perf_counter() - t0 < 20 and not (tmp_path / "f.glb").exists()
    prepared = bake_module.prepare(bake_module.source_mesh("puff", (1.0, 1.0, 1.0)), 0.25)
    with pytest.raises(OutputError):
        bake_module.check_bake_size(prepared, 10_000, sequence=False)
    bake_module.check_bake_size(prepared, 10_000, sequence=True)  # one file a frame: no container limit
    monkeypatch.setattr(hostmem, "available_bytes", lambda: 1 << 30)
    with pytest.raises(DeviceLimitError, match=r"baking 5000 frames of 40,962 vertices needs about .* GB of memory at its peak"):
        bake_module.check_bake_size(prepared, 5000, sequence=True)


def test_bake_mesh_estimates_follow_the_measured_sizes(ctx, tmp_path):
    """glb_size() is the written file's length to within its JSON; the weights of the step
    animation are sparse (8 bytes a key, not 4 x frames a key: they grew as frames squared)."""
    import pygltflib

    from vkclouds import bake as bake_module
    from vkclouds.config import Config

    prepared = bake_module.prepare(bake_module.source_mesh("torus", (1.0, 1.0, 1.0)), 2.0)
    baked = bake_module.bake(prepared, Config(), [k / 30 for k in range(40)], ctx=ctx)
    (name,) = bake_module.write_baked(baked, str(tmp_path / "t.glb"))
    size = Path(name).stat().st_size
    want = bake_module.glb_size(len(prepared.positions), len(prepared.faces), 40)
    assert 0.97 * want < size <= want, (size, want)
    g = pygltflib.GLTF2().load(name)
    weights = g.accessors[g.animations[0].samplers[0].output]
    assert weights.bufferView is None and weights.count == 40 * 39 and weights.sparse.count == 39
    dense = np.zeros(40 * 39, np.float32)
    blob = g.binary_blob()
    iv, vv = g.bufferViews[weights.sparse.indices.bufferView], g.bufferViews[weights.sparse.values.bufferView]
    at = np.frombuffer(blob[iv.byteOffset : iv.byteOffset + iv.byteLength], np.uint32)
    dense[at] = np.frombuffer(blob[vv.byteOffset : vv.byteOffset + vv.byteLength], np.float32)
    keys = dense.reshape(40, 39)
    assert not keys[0].any() and all(keys[k, k - 1] == 1 and keys[k].sum() == 1 for k in range(1, 40))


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
    proc = run_cli(
        "capture", "--preset", preset_with(tmp_path, f'path = "{path}"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png")
    )
    assert_one_line_error(proc, 2, [path, contains])


def test_meshes_json_nested_too_deeply_is_one_line(tmp_path):
    (tmp_path / "deep.gltf").write_text("[" * 200_000 + "]" * 200_000)
    proc = run_cli(
        "capture", "--preset", preset_with(tmp_path, 'path = "deep.gltf"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png")
    )
    assert_one_line_error(proc, 2, ["deep.gltf", "nested too deeply"])


@pytest.mark.parametrize("coordinate", ["1e300", "1e39", "-4e38"])
def test_meshes_coordinates_beyond_float32_are_refused(tmp_path, coordinate):
    (tmp_path / "far.obj").write_text(f"v 0 0 0\nv {coordinate} 0 0\nv 0 1 0\nf 1 2 3\n")
    proc = run_cli(
        "capture", "--preset", preset_with(tmp_path, 'path = "far.obj"'), "--width", "32", "--height", "18", "-o", str(tmp_path / "out.png")
    )
    assert_one_line_error(proc, 2, ["far.obj", "not finite numbers in float32"])
