"""The host-GPU contracts besides the Frame block (vkclouds/scene/layouts.py), each declared once
here: the std430 structs and push-constant blocks the host fills (their numpy dtypes come from
the same declaration), the constants both sides use, and the specialisation-constant ids.

tools/compile_shaders.py writes the GLSL of each contract into its include (CONTRACT_FILES), and
``--check`` (CI) fails when an include differs from what this module generates, so the shaders
and the host cannot drift apart. Edit here, then run tools/compile_shaders.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# GLSL type -> (numpy scalar, shape, alignment in bytes: std430's and std140's, which differ only
# in arrays and structs, rounded up to 16 there)
_TYPES = {
    "uint": (np.uint32, (), 4),
    "int": (np.int32, (), 4),
    "float": (np.float32, (), 4),
    "vec2": (np.float32, (2,), 8),
    "vec3": (np.float32, (3,), 16),
    "vec4": (np.float32, (4,), 16),
    "ivec4": (np.int32, (4,), 16),
    "uvec4": (np.uint32, (4,), 16),
    "mat4": (np.float32, (4, 4), 16),
}


@dataclass(frozen=True)
class Field:
    type: str
    name: str
    doc: str = ""
    count: int = 1  # an array of ``count`` (vec4-aligned types only: std430 strides them by their size)


@dataclass(frozen=True)
class Struct:
    """A struct or a block the host fills, in one layout format for both rules: ``layout``
    "std430" (storage buffers, push constants) or "std140" (uniform blocks: the Frame block,
    vkclouds/scene/layouts.py)."""

    name: str
    fields: tuple[Field, ...]
    doc: str
    layout: str = "std430"

    @property
    def dtype(self) -> np.dtype:
        """The layout as a numpy dtype (what the host writes into the buffer). Arrays are of
        16-byte aligned types only, so their stride is their element's size in both rules."""
        names, formats, offsets, pos, align = [], [], [], 0, 16 if self.layout == "std140" else 4
        for f in self.fields:
            scalar, shape, a = _TYPES[f.type]
            if f.count > 1 and a != 16:
                raise ValueError(f"{self.name}.{f.name}: arrays of {f.type} are not declared here")
            pos = -(-pos // a) * a
            names.append(f.name)
            full = (f.count, *shape) if f.count > 1 else shape
            formats.append((scalar, full) if full else scalar)
            offsets.append(pos)
            pos += np.dtype(scalar).itemsize * int(np.prod(shape, dtype=int)) * f.count
            align = max(align, a)
        return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": -(-pos // align) * align})

    @property
    def offsets(self) -> dict[str, int]:
        dt = self.dtype
        return {name: dt.fields[name][1] for name in dt.names}

    def glsl(self) -> str:
        lines = [f"// {self.doc}", f"struct {self.name} {{"]
        for f in self.fields:
            decl = f"    {f.type} {f.name}{f'[{f.count}]' if f.count > 1 else ''};"
            lines.append(f"{decl:<24}// {f.doc}" if f.doc else decl)
        return "\n".join([*lines, "};"])


@dataclass(frozen=True)
class Constant:
    type: str
    name: str
    value: float | int
    doc: str

    def glsl(self) -> str:
        v = f"{self.value}u" if self.type == "uint" else repr(float(self.value)) if self.type == "float" else str(self.value)
        return f"const {self.type} {self.name} = {v};  // {self.doc}"


@dataclass(frozen=True)
class SpecId:
    name: str  # the GLSL constant's name; the macro is NAME_ID
    id: int
    doc: str

    def glsl(self) -> str:
        return f"#define {self.name}_ID {self.id}  // {self.doc}"


@dataclass(frozen=True)
class BindingId:
    """A descriptor binding number of set 0, by name: the shaders' NAME_BINDING, the host's
    ``.binding`` (the set layouts themselves are reflected from the SPIR-V)."""

    name: str  # the macro is NAME_BINDING
    binding: int
    doc: str

    def glsl(self) -> str:
        return f"#define {self.name}_BINDING {self.binding}  // {self.doc}"


# ---------------------------------------------------------------- the culling pass (glsl/cull.comp)
PATCH = Struct(
    "Patch",
    (
        Field("vec2", "lo", "min corner, level-local metres"),
        Field("uint", "id", "its control point in the tessellated pipeline's vertex buffer"),
        Field("uint", "pad"),
        Field("uvec4", "corners", "its corners in the far pipeline's lattice"),
    ),
    "a patch of the 1 m level, nearest the level's centre first (vkclouds/scene/plane.py: patch_table)",
)
BLOCK = Struct(
    "Block",
    (
        Field("vec4", "box", "min i, j and max i, j of its cells, in the ring's own cells"),
        Field("uint", "first", "its first index in the ring's index list"),
        Field("uint", "count", "its indices"),
        Field("uint", "pad0"),
        Field("uint", "pad1"),
    ),
    "a block of a ring's cells, culled as one (vkclouds/scene/plane.py: block_table)",
)
COMMAND = Struct(
    "Command",
    (
        Field("uint", "index_count"),
        Field("uint", "instance_count"),
        Field("uint", "first_index"),
        Field("int", "vertex_offset"),
        Field("uint", "first_instance"),
    ),
    "VkDrawIndexedIndirectCommand",
)
CULL_PUSH = Struct(
    "CullPush",
    (
        Field("uint", "patch_count", "patches of the 1 m level"),
        Field("uint", "flags", "FLAT: every kept patch as triangles, no rings (the benchmark's baseline); KEEP_ALL: no culling"),
        Field("uint", "near_max", "tessellated draw slots"),
        Field("uint", "ring_max", "slots of each ring region"),
        Field("uint", "budget", "a tessellated draw ends once its vertex bound passes this"),
        Field("uint", "block_max", "blocks of the largest hole variant"),
    ),
    "the culling pass's push constants",
)
FLAT = Constant("uint", "FLAT", 1, "CullPush.flags: the flat baseline")
KEEP_ALL = Constant("uint", "KEEP_ALL", 2, "CullPush.flags: no frustum or fog culling")
FAR_MARGIN = Constant("float", "FAR_MARGIN", 0.9, "a patch whose edges' largest tessellation level is below this is drawn as two triangles")
COUNTS = Constant("uint", "COUNTS", 4, "the Draws buffer's counts, before its commands")
CULL_GROUP = SpecId("GROUP", 3, "the culling pass's workgroup size: 256 on a GPU, 32 on a CPU device")
PATCHES_BINDING = BindingId("PATCHES", 2, "the 1 m level's patches (Patch)")
BLOCKS_BINDING = BindingId("BLOCKS", 3, "the rings' blocks (Block)")
DRAWS_BINDING = BindingId("DRAWS", 4, "the counts and indirect commands the culling pass writes")
INDICES_BINDING = BindingId("INDICES", 5, "the culled index lists (and the pass's scratch)")
CULL_BINDINGS = (PATCHES_BINDING, BLOCKS_BINDING, DRAWS_BINDING, INDICES_BINDING)

# ---------------------------------------------------------------- the noise volume (glsl/noise.comp)
NOISE_PUSH = Struct(
    "NoisePush",
    (
        Field("ivec4", "origin", "xyz: voxel offset of the generated domain (tiling tests); w: size N"),
        Field("ivec4", "cells", "cell count (period) per channel"),
        Field("uvec4", "key", "per-channel hash key (from the seed), xyz used", 4),
    ),
    "the noise generator's push constants (vkclouds/worley/volume.py)",
)
SUBSAMPLES = SpecId("SUBSAMPLES", 3, "sub-samples per axis (ids 0..2: the workgroup size)")
CHANNELS = SpecId("CHANNELS", 4, "1..4")
MAPPING = SpecId("MAPPING", 5, "0: cos(d), 1: 1 - d")
INVERT = SpecId("INVERT", 6, "1 - value")
NOISE_SPECS = (SUBSAMPLES, CHANNELS, MAPPING, INVERT)
NOISE_OUT_BINDING = BindingId("NOISE_OUT", 0, "the volume the generator writes (a storage image)")

# ---------------------------------------------------------------- the cloud pipelines (glsl/clouds.*, objects, sky, background)
LAYER_COUNT = SpecId("LAYER_COUNT", 0, "noise layers of the sea, 1..4 (glsl/include/frame.glsl)")
PARALLAX = SpecId("PARALLAX", 1, "far patches and rings light where the view ray meets the finest surface (glsl/clouds.frag)")
FOG_BEYOND = SpecId("FOG_BEYOND", 2, "the objects' fog uses the estimate beyond the drawn sea (glsl/objects.frag)")
AOV = SpecId("AOV", 4, "the quantity a render pass writes, 0: the beauty (glsl/include/aov.glsl)")
VERTEX_LIGHT = SpecId(
    "VERTEX_LIGHT", 5, "a cloud mesh whose triangles are a few pixels: every layer's light from the vertices (glsl/include/mesh_shade.glsl)"
)
LOOK = SpecId(
    "LOOK",
    6,
    "what of the cloudscape is compiled in (vkclouds/scene/layouts.py, look_bits): 1 the aperiodic lookup, 2 the formations, "
    "4 their shadows, 8 a weather map",
)
CLOUD_CLAMP = SpecId(
    "CLOUD_CLAMP",
    7,
    "the light pass's target stores 0..1 (8-bit): each surface's light is clamped before a pixel's samples are averaged, as each "
    "sample's store would (glsl/include/sea_light.glsl)",
)
CLOUD_SPECS = (LAYER_COUNT, PARALLAX, FOG_BEYOND, AOV, VERTEX_LIGHT, LOOK, CLOUD_CLAMP)
SEA_SLICES = Constant("int", "SEA_SLICES", 5, "array layers of a slot's noise planes: the 4 layers, then the coverage")
COVERAGE_SLICE = Constant("int", "COVERAGE_SLICE", 4, "the coverage field's layer")
FIELD_PLANE = Constant(
    "float", "FIELD_PLANE", 0.37, "the volume's plane (v) the low fields are cut from: the coverage, the formations (any fixed one)"
)
SLICE_GROUP = Constant("uint", "SLICE_GROUP", 8, "glsl/sea_slice.comp's workgroups' side")
TANGENT = Constant(
    "float", "TANGENT_STEP", 0.05, "the noise volume's g, b: differences one this many periods along u and -w (vkclouds/worley/volume.py)"
)
TILE_SPACING = Constant(
    "float", "TILE_SPACING", 1.5, "periods between the hexagons of the aperiodic lookup (glsl/include/tiles.glsl, tests/support/oracles.py)"
)
TILE_CUT = Constant(
    "float",
    "TILE_CUT",
    0.05,
    "the share of the blend a hexagon of the aperiodic lookup needs to be tapped: less gets none (glsl/include/tiles.glsl)",
)
BAKE_GROUP = Constant("uint", "BAKE_GROUP", 64, "glsl/mesh_bake.comp's workgroup size")
# the set every cloud pipeline, the noise-plane pass, the culling pass and the bake share
FRAME_BINDING = BindingId("FRAME", 0, "the Frame uniform block (glsl/include/frame.glsl)")
VOLUME_BINDING = BindingId("VOLUME", 1, "the sea's noise volume: the noise and its differences")
PLANES_BINDING = BindingId("PLANES", 2, "the frame's planes of the noise (RGBA16F; the noise-plane pass writes them)")
HEIGHTS_BINDING = BindingId("HEIGHTS", 3, "... their first channel alone (R16F)")
WEATHER_BINDING = BindingId("WEATHER", 6, "the weather map")
POINTS_BINDING = BindingId("POINTS", 4, "the mesh bake's welded points")
BAKED_BINDING = BindingId("BAKED", 5, "the mesh bake's output (and the volume bake's heights)")
SURFACE_BINDING = BindingId(
    "SURFACE", 7, "the sea's surface buffer, first half (the geometry pass writes it, the light pass reads it: glsl/include/surface.glsl)"
)
SURFACE_MORE_BINDING = BindingId("SURFACE_MORE", 8, "... its second half")
CLOUD_BINDINGS = (
    FRAME_BINDING,
    VOLUME_BINDING,
    PLANES_BINDING,
    HEIGHTS_BINDING,
    WEATHER_BINDING,
    POINTS_BINDING,
    BAKED_BINDING,
    SURFACE_BINDING,
    SURFACE_MORE_BINDING,
)
BAKE_PUSH = Struct("BakePush", (Field("uint", "count", "welded points to bake"),), "the mesh bake's push constants (vkclouds/renderer/bake.py)")
SEA_BAKE_PUSH = Struct(
    "SeaBakePush",
    (
        Field("vec2", "origin", "the first plane point's x, z (m)"),
        Field("float", "step", "metres between points: the bake's voxel"),
        Field("uint", "columns", "points along x"),
        Field("uint", "rows", "... and along z"),
    ),
    "the volume bake's push constants (vkclouds/renderer/bake.py)",
)
SEA_BAKE_GROUP = Constant("uint", "SEA_BAKE_GROUP", 8, "glsl/sea_bake.comp's workgroups' side")
MESH_MAX_LEVEL = Constant(
    "float", "MESH_MAX_LEVEL", 8.0, "a cloud mesh's tessellation cap (its triangles are split beforehand: vkclouds/scene/meshes.py)"
)
MESH_STRIDE = Constant("int", "MESH_STRIDE", 8, "floats a cloud-mesh vertex: position, smooth normal, displacement share, edge spacing")

# ---------------------------------------------------------------- the viewer's panel (glsl/ui.*)
SRGB_TARGET = SpecId("SRGB_TARGET", 0, "the panel draws into an sRGB image: ImGui's colours are decoded first (glsl/ui.frag)")
UI_SPECS = (SRGB_TARGET,)
UI_PUSH = Struct(
    "UiPush",
    (Field("vec2", "scale", "ImGui's pixels to clip space: 2 / the display size"), Field("vec2", "offset", "then this (-1, -1)")),
    "the panel's push constants (vkclouds/renderer/ui.py)",
)
# the screen passes' own sets (the panel, the display pass, the AOV view)
SOURCE_BINDING = BindingId("SOURCE", 0, "the picture a screen pass reads: the panel's atlas, the scene's linear frame, an AOV's values")
LUT_BINDING = BindingId("LUT", 1, "the display pass's 3D LUT (an OpenColorIO view, baked)")
# ---------------------------------------------------------------- the FMA micro-benchmark (glsl/fma.comp, vkclouds/bench.py)
FMA_PUSH = Struct("FmaPush", (Field("float", "a", "x <- fma(x, a, b)"), Field("float", "b")), "the FMA benchmark's push constants")
SINK_BINDING = BindingId("SINK", 0, "where the FMA chains' sums go (so none is dead code)")

AOV_DEPTH = Constant("int", "AOV_DEPTH", 1, "AOV: linear depth in metres along the camera's axis (+inf where nothing is)")
AOV_NORMAL = Constant("int", "AOV_NORMAL", 2, "AOV: the geometric world normal, the triangle's own side")
AOV_MASK = Constant("int", "AOV_MASK", 3, "AOV: the sea in r, the background clouds in g, the objects in b")
AOVS = {"depth": AOV_DEPTH.value, "normal": AOV_NORMAL.value, "mask": AOV_MASK.value}  # AOV's values by name (0: the beauty)

# every module with push constants -> the contract struct its block holds (tests/unit/test_contracts.py)
PUSH_BLOCKS = {
    "cull.comp.spv": CULL_PUSH,
    "noise.comp.spv": NOISE_PUSH,
    "mesh_bake.comp.spv": BAKE_PUSH,
    "sea_bake.comp.spv": SEA_BAKE_PUSH,
    "ui.vert.spv": UI_PUSH,
    "fma.comp.spv": FMA_PUSH,
}

# include file (under glsl/include/) -> what it declares, in order
CONTRACT_FILES = {
    "cull_contract.glsl": (PATCH, BLOCK, COMMAND, CULL_PUSH, FLAT, KEEP_ALL, FAR_MARGIN, COUNTS, CULL_GROUP, *CULL_BINDINGS),
    "noise_contract.glsl": (NOISE_PUSH, *NOISE_SPECS, NOISE_OUT_BINDING),
    "ui_contract.glsl": (*UI_SPECS, UI_PUSH, SOURCE_BINDING, LUT_BINDING),
    "fma_contract.glsl": (FMA_PUSH, SINK_BINDING),
    "cloud_contract.glsl": (
        *CLOUD_SPECS,
        SEA_SLICES,
        COVERAGE_SLICE,
        FIELD_PLANE,
        SLICE_GROUP,
        TANGENT,
        TILE_SPACING,
        TILE_CUT,
        AOV_DEPTH,
        AOV_NORMAL,
        AOV_MASK,
        BAKE_GROUP,
        BAKE_PUSH,
        SEA_BAKE_GROUP,
        SEA_BAKE_PUSH,
        *CLOUD_BINDINGS,
        MESH_MAX_LEVEL,
        MESH_STRIDE,
    ),
}


def contract_glsl(name: str) -> str:
    """The whole text of the generated include ``name`` (a key of CONTRACT_FILES)."""
    guard = "VKCLOUDS_" + name.upper().replace(".", "_")
    body = "\n\n".join(item.glsl() for item in CONTRACT_FILES[name])
    return (
        f"// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.\n"
        f"#ifndef {guard}\n#define {guard}\n\n{body}\n\n#endif\n"
    )
