"""World meshes: glTF/OBJ files and the cloud shapes as objects, the cloud material on them
(welded, so no seam opens), the sea meeting them, culling, the bake for engines, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from support.meshes import gltf_accessor, played_frames, preset_with, seamed_sphere, split_cube, write_glb
from support.oracles import tiled

from vkclouds.config import Config, WorldObject, apply_overrides
from vkclouds.errors import ConfigError
from vkclouds.gpu.commands import PipelineStatistics
from vkclouds.meshfiles import Mesh
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera
from vkclouds.scene.meshes import weld

W, H = 160, 120


HIGH = 120.0  # objects float this far above the sea: behind them is sky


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
    ``aperiodic`` (tests/support/oracles.py: tiled)."""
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


def test_meshes_vanishing_triangles_fail_the_api_before_the_gpu(tmp_path, monkeypatch):
    import vkclouds
    from vkclouds.gpu import context

    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    monkeypatch.setattr(context.Context, "__init__", lambda *a, **k: pytest.fail("a Vulkan context was opened"))
    with pytest.raises(ConfigError, match="it holds no triangles"):
        vkclouds.render(preset=preset_with(tmp_path, 'path = "flat.obj"'), width=32, height=18)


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
    assert weights.bufferView is None and weights.count == 41 * 39 and weights.sparse.count == 40
    keys = gltf_accessor(g, g.binary_blob(), g.animations[0].samplers[0].output).reshape(41, 39)
    assert not keys[0].any() and all(keys[k, k - 1] == 1 and keys[k].sum() == 1 for k in range(1, 40))
    assert keys[40, 38] == 1 and keys[40].sum() == 1  # the end key: the last frame again


def test_a_looped_bake_plays_every_frame_with_its_occlusion(ctx, tmp_path):
    """Played as three.js's LoopRepeat plays a clip (time modulo its length, STEP keys), N frames
    at fps show each frame, the last one too, for 1 / fps, then frame 0 again: the clip is N / fps
    long. The colour (occlusion) is morphed with the positions: each frame shows its own."""
    from vkclouds import bake as bake_module
    from vkclouds.config import Config

    frames, fps = 6, 12.0
    prepared = bake_module.prepare(bake_module.source_mesh("torus", (1.0, 1.0, 1.0)), 2.0)
    baked = bake_module.bake(prepared, Config(), [5.0 + k / fps for k in range(frames)], ctx=ctx)
    (name,) = bake_module.write_baked(baked, str(tmp_path / "loop.glb"))
    played = played_frames(name, fps, frames)
    assert played["interpolation"] == "STEP" and played["length"] == pytest.approx(frames / fps, abs=1e-6)
    for k, (p, c) in enumerate(played["shown"]):
        want = k % frames
        assert np.abs(p - baked.positions[want]).max() < 1e-4, (k, want)
        assert np.abs(c[:, :3] - baked.occlusion[want][:, None]).max() < 1e-5 and np.all(c[:, 3] == 1), (k, want)
    occ = baked.occlusion
    assert max(np.abs(occ[k] - occ[0]).max() for k in range(frames)) > 0.01  # the occlusion does change over the loop
