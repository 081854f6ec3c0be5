"""The passes of a frame, each the owner of its resources and the recorder of its commands
(renderer/clouds.py: record_frame lists them in order):

- compute, before the render pass: ``CullPass`` (glsl/cull.comp: what is drawn, as indirect
  draws and index lists) and ``SlicePass`` (glsl/sea_slice.comp: the frame's planes of the noise);
- in the render pass: ``ObjectsPass`` (first, so the depth test spares the sea's dear fragments
  behind them), ``SeaPass`` (the tessellated 1 m patches, the far patches or the flat baseline,
  the rings), ``SkyPass`` (where nothing is) and ``BackgroundPass`` (blended over the sky);
- on the deferred path the first three draw in the geometry pass (``GeometryEnd``), the sea
  writing the surface buffer instead of its light, and ``LightPass`` lights the sea once a pixel
  in the target's render pass after it (``RenderPassEnd``), the background clouds after it.

Per-frame-in-flight resources live with the pass that writes them, one entry a slot; the draw
passes read the frame's descriptor set and pipelines from the ``Frame`` (renderer/clouds.py).
"""

from __future__ import annotations

import math

import numpy as np

from vkclouds.gpu import ComputePipeline, GpuObject
from vkclouds.gpu.commands import (
    INDIRECT_STRIDE,
    bind_index_buffer,
    bind_vertex_buffer,
    draw,
    draw_indexed,
    draw_indexed_indirect,
    draw_indexed_indirect_count,
)
from vkclouds.gpu.memory import compute_image, culled_buffer, index_buffer, storage_input, vertex_buffer
from vkclouds.gpu.pipelines import reflected_bindings
from vkclouds.gpu.shaders import load_spirv
from vkclouds.scene.contracts import (
    BLOCKS_BINDING,
    COUNTS,
    CULL_GROUP,
    CULL_PUSH,
    DRAWS_BINDING,
    FLAT,
    FRAME_BINDING,
    HEIGHTS_BINDING,
    INDICES_BINDING,
    KEEP_ALL,
    PATCHES_BINDING,
    PLANES_BINDING,
    SEA_SLICES,
    SLICE_GROUP,
    VOLUME_BINDING,
)
from vkclouds.scene.layouts import MAX_LEVELS
from vkclouds.scene.objects import cloud_vertices, object_reach, object_vertices
from vkclouds.scene.plane import block_table, patch_table

CULL_SHADER = "cull.comp"
SLICE_SHADER = "sea_slice.comp"  # the layers' and the coverage's planes of the noise, every frame
COUNTS_BYTES = 4 * COUNTS.value  # the Draws buffer's counts, before its commands
# llvmpipe (Mesa 22.3) silently drops tessellated output past 65,536 vertices in one draw
# (16-bit element indices after the tessellator): split the tessellated patches into draws whose
# vertex bound stays under that.
TESS_VERTICES_PER_DRAW = 60000


class CullPass(GpuObject):
    """The culling pass: its static tables (the 1 m level's patches, the rings' blocks), its
    draw-slot regions and, per slot, the Draws buffer and index lists it writes."""

    def __init__(self, ctx, mesh, ring, ubos, sea_image, sampler, max_level: float, draw_path: str):
        super().__init__(ctx, "the culling pass")
        self.mesh, self.draw_path = mesh, draw_path
        try:
            self.patch_buf = self.keep(storage_input(ctx, patch_table(mesh), "the culling pass's patches"))
            blocks, self.block_max = block_table(ring)
            self.block_buf = self.keep(storage_input(ctx, blocks, "the culling pass's ring blocks"))
            top = 2 * math.ceil((max_level - 1) / 2) + 1  # the largest patch: fractional-odd level, + 2 points a side
            largest = (top + 2) ** 2
            self.budget = TESS_VERTICES_PER_DRAW - largest
            self.near_max = math.ceil(mesh.patches * largest / self.budget) + 1
            self.ring_max = (MAX_LEVELS - 1) * self.block_max
            self.command_slots = self.near_max + 1 + 2 * self.ring_max
            code = load_spirv(CULL_SHADER)
            self.pipeline = self.keep(
                ComputePipeline(
                    ctx,
                    code,
                    reflected_bindings({CULL_SHADER: code}),
                    push_size=CULL_PUSH.dtype.itemsize,
                    max_sets=len(ubos),
                    spec={CULL_GROUP.id: 32 if ctx.is_cpu else 256},
                    label="the culling pass",
                )
            )
            self.draws, self.indices, self.sets = [], [], []
            for i, ubo in enumerate(ubos):
                draws = self.keep(culled_buffer(ctx, COUNTS_BYTES + INDIRECT_STRIDE * self.command_slots, "indirect", f"the indirect draws ({i})"))
                # the tessellated patches' control points, then the far patches' triangles
                # (and the culling pass's per-patch scratch: 8 uints a patch in all)
                indices = self.keep(culled_buffer(ctx, 4 * 8 * mesh.patches, "index", f"the culled index lists ({i})"))
                s = self.pipeline.layout.allocate_set()
                s.write_buffer(FRAME_BINDING.binding, ubo)
                s.write_image(VOLUME_BINDING.binding, sea_image, sampler)  # (frame.glsl declares it: the layout is reflected)
                s.write_buffer(PATCHES_BINDING.binding, self.patch_buf)
                s.write_buffer(BLOCKS_BINDING.binding, self.block_buf)
                s.write_buffer(DRAWS_BINDING.binding, draws)
                s.write_buffer(INDICES_BINDING.binding, indices)
                self.draws.append(draws)
                self.indices.append(indices)
                self.sets.append(s)
        except BaseException:
            self.close()
            raise

    name, stage = "cull", "compute"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.flat, frame.keep_all)

    def record(self, cmd, frame) -> None:
        flags = (FLAT.value if frame.flat else 0) | (KEEP_ALL.value if frame.keep_all else 0)
        push = np.array((self.mesh.patches, flags, self.near_max, self.ring_max, self.budget, self.block_max), CULL_PUSH.dtype).tobytes()
        self.pipeline.dispatch(cmd, (1, 1, 1), self.sets[frame.slot], push=push)

    def indirect(self, cmd, slot: int, region: int, count_index: int, slots: int) -> None:
        """The draws of one command region: as many as the pass counted, or every slot."""
        if slots <= 0:
            return
        buf = self.draws[slot]
        offset = COUNTS_BYTES + INDIRECT_STRIDE * region
        limit = int(self.ctx.limits.maxDrawIndirectCount)  # 1 without multiDrawIndirect, >= 65,535 with it
        if self.draw_path == "count":
            # (a region holds at most one run of blocks in two, far below the limit of any device)
            draw_indexed_indirect_count(cmd, buf, offset, buf, 4 * count_index, min(slots, limit))
        elif self.draw_path == "multi":
            for first in range(0, slots, limit):
                draw_indexed_indirect(cmd, buf, offset + INDIRECT_STRIDE * first, min(limit, slots - first))
        else:
            for i in range(slots):
                draw_indexed_indirect(cmd, buf, offset + INDIRECT_STRIDE * i, 1)

    def read(self, slot: int, lists: bool = True) -> tuple:
        """(counts, commands, index lists or None) the pass wrote into ``slot`` (once the GPU is done)."""
        raw = self.draws[slot].read(np.uint32)
        counts, cmds = raw[: COUNTS.value], raw[COUNTS.value :].reshape(-1, 5)
        return counts, cmds, self.indices[slot].readback(np.uint32) if lists else None


class SlicePass(GpuObject):
    """The noise-plane pass: per slot, the frame's planes of every layer and of the coverage field
    (RGBA16F: the noise and its differences; R16F: the heights alone), which the draws sample."""

    def __init__(self, ctx, ubos, sea_image, sampler):
        super().__init__(ctx, "the noise-plane pass")
        self.extent = sea_image.extent
        try:
            code = load_spirv(SLICE_SHADER)
            self.pipeline = self.keep(
                ComputePipeline(ctx, code, reflected_bindings({SLICE_SHADER: code}), max_sets=len(ubos), label="the noise-plane pass")
            )
            self.slices, self.heights, self.sets = [], [], []
            w, _, d = self.extent
            for i, ubo in enumerate(ubos):
                planes = self.keep(
                    compute_image(ctx, w, d, "VK_FORMAT_R16G16B16A16_SFLOAT", f"the sea's noise planes ({i})", layers=SEA_SLICES.value)
                )
                heights = self.keep(compute_image(ctx, w, d, "VK_FORMAT_R16_SFLOAT", f"the sea's height planes ({i})", layers=SEA_SLICES.value))
                s = self.pipeline.layout.allocate_set()
                s.write_buffer(FRAME_BINDING.binding, ubo)
                s.write_image(VOLUME_BINDING.binding, sea_image, sampler)
                s.write_image(PLANES_BINDING.binding, planes)
                s.write_image(HEIGHTS_BINDING.binding, heights)
                self.slices.append(planes)
                self.heights.append(heights)
                self.sets.append(s)
        except BaseException:
            self.close()
            raise

    name, stage = "slices", "compute"

    def key(self, frame) -> tuple:
        return (frame.slot,)

    def record(self, cmd, frame) -> None:
        self.dispatch(cmd, frame.slot)

    def dispatch(self, cmd, slot: int) -> None:
        w, _, d = self.extent  # every draw of the sea (the flat baseline too) samples the planes
        self.pipeline.dispatch(cmd, (-(-w // SLICE_GROUP.value), -(-d // SLICE_GROUP.value), SEA_SLICES.value), self.sets[slot])


class ObjectsPass(GpuObject):
    """The world objects: one vertex buffer of every solid object's triangles, and the
    cloud-material meshes (welded: vkclouds/scene/meshes.py) as indexed tessellation patches."""

    # llvmpipe (Mesa 22.3) drops tessellated output past 65,536 vertices in one draw (as the
    # sea's patches: TESS_VERTICES_PER_DRAW): a cloud mesh's patches are drawn in runs of this
    # many, each patch at most MESH_MAX_LEVEL on every edge (at most 64 vertices: 45 inside)
    PATCHES_PER_DRAW = 1024
    # a level of detail whose mean edge projects to at most this many pixels is lit from its
    # vertices (llvmpipe shades such small triangles in whole 4 x 4 blocks, several times a pixel)
    VERTEX_LIGHT_PX = 12.0

    def __init__(self, ctx, objects):
        super().__init__(ctx, "the world objects")
        self.objects = tuple(objects)
        verts = object_vertices(self.objects)
        self.count = len(verts)
        cloud, indices, self.cloud_parts = cloud_vertices(self.objects)
        self.cloud_closed = all(p.closed for p in self.cloud_parts)
        self.cloud_indices = len(indices)
        try:
            self.vbuf = self.keep(vertex_buffer(ctx, verts, "the world objects")) if len(verts) else None
            self.cloud_vbuf = self.keep(vertex_buffer(ctx, cloud, "the cloud meshes")) if len(indices) else None
            self.cloud_ibuf = None
            if len(indices):
                self.cloud_ibuf = self.keep(index_buffer(ctx, len(indices), "the cloud meshes' triangles"))
                self.cloud_ibuf.write(indices)
        except BaseException:
            self.close()
            raise
        # each object's centre across and the radius of a circle around it (for the choice of
        # the object pipeline with or without the estimate beyond the drawn sea)
        self.reach = object_reach(self.objects)

    @property
    def has_clouds(self) -> bool:
        return self.cloud_ibuf is not None

    def mesh_faces(self, mirrored: bool) -> str | None:
        """The cloud meshes' faces to cull: their insides, where every one is closed (welded
        watertight: its inside is never seen), none otherwise. Their triangles wind
        counter-clockwise seen from outside, which the projection's flip of y makes Vulkan's
        back faces, unless the camera's axes are mirrored (cube-map faces)."""
        if not self.has_clouds or not self.cloud_closed:
            return None
        return "VK_CULL_MODE_FRONT_BIT" if mirrored else "VK_CULL_MODE_BACK_BIT"

    def tessellated(self, camera, params, clouds) -> tuple[tuple[int, int, str], ...]:
        """The cloud-material objects to draw from this camera (those whose sphere, grown by how
        far the displacement moves them, meets the view), nearest first (so the depth test
        spares the fragments of those behind): (object, level of detail, path). The
        level is the coarsest whose longest edge projects to at most clouds.edge_px at the
        nearest point of a sphere around the object and whose edges still carry the first
        layer's features (three edges a feature: the band limit's full weight, and the first
        layer's light interpolates from the vertices) unless those project below the band limit
        (where no level carries them, the finest short enough); it is drawn untessellated (each
        welded vertex displaced once: path "direct", or "vertex" where its edges project to at
        most VERTEX_LIGHT_PX, lit from its vertices). Where even the finest level's edges are too
        long on screen, the finest, "tessellated". ``params``: the frame's decisions
        (scene/layouts.py: FrameParams), ``clouds`` the config's section."""
        eye = np.asarray(camera.position, np.float64)
        planes = np.asarray(params.frustum, np.float64)  # xyz inward normal, w distance
        bound = params.displacement_bound
        focal, band = params.focal_px, float(clouds.band_px)
        scale = focal / max(float(clouds.edge_px), 1e-6)
        feature = params.features[0]
        out = []
        for i, part in enumerate(self.cloud_parts):
            reach = part.radius + bound * part.share
            if np.any(planes[:, :3] @ np.asarray(part.centre) + planes[:, 3] < -reach):
                continue  # wholly outside the view, however far it is displaced: not drawn
            near = max(float(np.linalg.norm(np.asarray(part.centre) - eye)) - part.radius, 1e-3)
            tiny = feature * focal / near <= 2.0 * band
            short = [k for k, (_, _, longest, _) in enumerate(part.lods) if longest * scale / near <= 1.0]
            carried = [k for k in short if tiny or 2.0 * part.lods[k][3] <= feature]
            if not short:
                out.append((near, i, 0, "tessellated"))
                continue
            k = carried[-1] if carried else short[0]
            small = part.lods[k][3] * focal / near <= self.VERTEX_LIGHT_PX
            out.append((near, i, k, "vertex" if small else "direct"))
        return tuple((i, k, path) for _, i, k, path in sorted(out))

    def beyond(self, camera, clouds) -> bool:
        """Whether some object reaches past the rim fade's start (the fog's estimate is needed)."""
        r = self.reach
        return bool(len(r)) and bool(
            np.any(np.hypot(r[:, 0] - camera.position[0], r[:, 1] - camera.position[2]) + r[:, 2] >= clouds.fade_start * clouds.far_radius)
        )

    name, stage = "objects", "draw"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.pipelines.world, frame.objects_beyond, frame.mesh_tessellated)

    def record(self, cmd, frame) -> None:
        world = frame.pipelines.world
        if self.vbuf is not None:
            (world.objects if frame.objects_beyond else world.objects_near).bind(cmd, frame.set)
            bind_vertex_buffer(cmd, self.vbuf)
            draw(cmd, self.count)
        if self.cloud_ibuf is None:
            return
        bind_vertex_buffer(cmd, self.cloud_vbuf)
        bind_index_buffer(cmd, self.cloud_ibuf)
        chosen = frame.mesh_tessellated
        pipelines = {
            "tessellated": (world.cloud_mesh, world.cloud_mesh_near),
            "direct": (world.direct_mesh, world.direct_mesh_near),
            "vertex": (world.vertex_lit_mesh, world.vertex_lit_mesh_near),
        }
        for path, (beyond, near) in pipelines.items():  # the near ones are the tessellated ones
            runs = _runs([self.cloud_parts[i].lods[k][:2] for i, k, p in chosen if p == path])
            if not runs:
                continue
            (beyond if frame.objects_beyond else near).bind(cmd, frame.set)
            step = 3 * self.PATCHES_PER_DRAW if path == "tessellated" else 1 << 30
            for first, count in runs:
                for start in range(first, first + count, step):
                    draw_indexed(cmd, min(step, first + count - start), start)


def _runs(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """(first, count) ranges with the adjacent ones merged."""
    out: list[list[int]] = []
    for first, count in ranges:
        if out and out[-1][0] + out[-1][1] == first:
            out[-1][1] += count
        else:
            out.append([first, count])
    return [(a, b) for a, b in out]


class SeaPass(GpuObject):
    """The sea: the tessellated 1 m patches, the far patches (or the flat baseline), the rings, all
    drawn from the culling pass's indirect commands."""

    def __init__(self, ctx, mesh, ring, cull: CullPass):
        super().__init__(ctx, "the sea")
        self.cull = cull
        try:
            self.vbuf = self.keep(vertex_buffer(ctx, mesh.patch_min, "the cloud-plane patches"))
            self.corner_vbuf = self.keep(vertex_buffer(ctx, mesh.lattice, "the cloud-plane corner lattice"))
            self.ring_vbuf = self.keep(vertex_buffer(ctx, ring.lattice, "the ring lattice"))
            self.ring_ibuf = self.keep(index_buffer(ctx, len(ring.indices), "the ring cells"))
            self.ring_ibuf.write(ring.indices)
        except BaseException:
            self.close()
            raise

    name, stage = "sea", "draw"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.flat, frame.pipelines.flat if frame.flat else frame.pipelines.sea, 1 if frame.flat else frame.level_count)

    def record(self, cmd, frame) -> None:
        c, sea, dset = self.cull, frame.pipelines.sea, frame.set
        indices = c.indices[frame.slot]
        if not frame.flat:
            sea.tessellated.bind(cmd, dset)
            bind_vertex_buffer(cmd, self.vbuf)
            bind_index_buffer(cmd, indices)
            c.indirect(cmd, frame.slot, 0, 0, c.near_max)
        (frame.pipelines.flat if frame.flat else sea.far).bind(cmd, dset)
        bind_vertex_buffer(cmd, self.corner_vbuf)
        bind_index_buffer(cmd, indices)
        c.indirect(cmd, frame.slot, c.near_max, 1, 1)
        levels = 1 if frame.flat else frame.level_count
        if levels > 1:  # (every ring in the culling pass's first ring region: glsl/cull.comp)
            bind_vertex_buffer(cmd, self.ring_vbuf)
            bind_index_buffer(cmd, self.ring_ibuf)
            sea.ring.bind(cmd, dset)
            c.indirect(cmd, frame.slot, c.near_max + 1, 2, (levels - 1) * c.block_max)


class RenderPassEnd:
    """The target's render pass's end: its store and MSAA resolve (a tiler or llvmpipe, which
    bins the draws, rasterises there). Its begin's clear colour is its part of the record key;
    on the deferred path it loads what the geometry pass drew instead (its draw: the light)."""

    name, stage = "finish", "end"
    label = "render pass"  # the figure of its draws where a device cannot time them one by one

    def key(self, frame) -> tuple:
        # (a new surface buffer rewrote the descriptor sets every command buffer bound)
        return (frame.clear_rgb, frame.path, frame.surface_generation)

    def begin(self, cmd, target, frame) -> None:
        target.begin(cmd, (*frame.clear_rgb, 1.0), load=frame.path == "deferred")

    def record(self, cmd, frame) -> None:
        pass  # (record_frame ends the render pass here)


class GeometryEnd:
    """The deferred path's geometry pass's end (its begin: the surface buffer's framebuffer over
    the target's colour and depth, cleared; vkclouds/gpu/targets.py: SurfaceBuffer): the world
    objects, the sea's surface buffer, the sky and the depth are stored for the light pass."""

    name, stage = "geometry", "end"
    label = "geometry pass"

    def key(self, frame) -> tuple:
        return (frame.clear_rgb,)

    def begin(self, cmd, target, frame) -> None:
        frame.renderer.surface_for(target).begin(cmd, target, (*frame.clear_rgb, 1.0))

    def record(self, cmd, frame) -> None:
        pass  # (record_frame ends the render pass here)


class LightPass:
    """The deferred path's light: one full-screen triangle in the target's render pass that
    lights the sea once a pixel from the surface buffer, over the samples the sea covers
    (glsl/include/sea_light.glsl)."""

    name, stage = "light", "draw"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.pipelines.world, frame.path)

    def record(self, cmd, frame) -> None:
        if frame.path == "deferred":
            frame.pipelines.world.light.bind(cmd, frame.set)
            draw(cmd, 3)


class SkyPass:
    """The sky, where nothing was drawn (one full-screen triangle at the far plane)."""

    name, stage = "sky", "draw"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.pipelines.world)

    def record(self, cmd, frame) -> None:
        frame.pipelines.world.sky.bind(cmd, frame.set)
        draw(cmd, 3)


class BackgroundPass:
    """The background clouds: after the sky, blended over it, depth-tested against the world,
    never in front of it (two triangles a billboard)."""

    name, stage = "background", "draw"

    def key(self, frame) -> tuple:
        return (frame.slot, frame.pipelines.world, frame.background_count if frame.background else 0)

    def record(self, cmd, frame) -> None:
        count = frame.background_count if frame.background else 0
        if count:
            frame.pipelines.world.background.bind(cmd, frame.set)
            draw(cmd, 6 * count)
