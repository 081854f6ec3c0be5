// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.
#ifndef VKCLOUDS_CLOUD_CONTRACT_GLSL
#define VKCLOUDS_CLOUD_CONTRACT_GLSL

#define LAYER_COUNT_ID 0  // noise layers of the sea, 1..4 (glsl/include/frame.glsl)

#define PARALLAX_ID 1  // far patches and rings light where the view ray meets the finest surface (glsl/clouds.frag)

#define FOG_BEYOND_ID 2  // the objects' fog uses the estimate beyond the drawn sea (glsl/objects.frag)

#define AOV_ID 4  // the quantity a render pass writes, 0: the beauty (glsl/include/aov.glsl)

#define VERTEX_LIGHT_ID 5  // a cloud mesh whose triangles are a few pixels: every layer's light from the vertices (glsl/include/mesh_shade.glsl)

#define LOOK_ID 6  // what of the cloudscape is compiled in (vkclouds/scene/layouts.py, look_bits): 1 the aperiodic lookup, 2 the formations, 4 their shadows, 8 a weather map

#define CLOUD_CLAMP_ID 7  // the light pass's target stores 0..1 (8-bit): each surface's light is clamped before a pixel's samples are averaged, as each sample's store would (glsl/include/sea_light.glsl)

const int SEA_SLICES = 5;  // array layers of a slot's noise planes: the 4 layers, then the coverage

const int COVERAGE_SLICE = 4;  // the coverage field's layer

const float FIELD_PLANE = 0.37;  // the volume's plane (v) the low fields are cut from: the coverage, the formations (any fixed one)

const uint SLICE_GROUP = 8u;  // glsl/sea_slice.comp's workgroups' side

const float TANGENT_STEP = 0.05;  // the noise volume's g, b: differences one this many periods along u and -w (vkclouds/worley/volume.py)

const float TILE_SPACING = 1.5;  // periods between the hexagons of the aperiodic lookup (glsl/include/tiles.glsl, tests/support/oracles.py)

const float TILE_CUT = 0.05;  // the share of the blend a hexagon of the aperiodic lookup needs to be tapped: less gets none (glsl/include/tiles.glsl)

const int AOV_DEPTH = 1;  // AOV: linear depth in metres along the camera's axis (+inf where nothing is)

const int AOV_NORMAL = 2;  // AOV: the geometric world normal, the triangle's own side

const int AOV_MASK = 3;  // AOV: the sea in r, the background clouds in g, the objects in b

const uint BAKE_GROUP = 64u;  // glsl/mesh_bake.comp's workgroup size

// the mesh bake's push constants (vkclouds/renderer/bake.py)
struct BakePush {
    uint count;         // welded points to bake
};

const uint SEA_BAKE_GROUP = 8u;  // glsl/sea_bake.comp's workgroups' side

// the volume bake's push constants (vkclouds/renderer/bake.py)
struct SeaBakePush {
    vec2 origin;        // the first plane point's x, z (m)
    float step;         // metres between points: the bake's voxel
    uint columns;       // points along x
    uint rows;          // ... and along z
};

#define FRAME_BINDING 0  // the Frame uniform block (glsl/include/frame.glsl)

#define VOLUME_BINDING 1  // the sea's noise volume: the noise and its differences

#define PLANES_BINDING 2  // the frame's planes of the noise (RGBA16F; the noise-plane pass writes them)

#define HEIGHTS_BINDING 3  // ... their first channel alone (R16F)

#define WEATHER_BINDING 6  // the weather map

#define POINTS_BINDING 4  // the mesh bake's welded points

#define BAKED_BINDING 5  // the mesh bake's output (and the volume bake's heights)

#define SURFACE_BINDING 7  // the sea's surface buffer, first half (the geometry pass writes it, the light pass reads it: glsl/include/surface.glsl)

#define SURFACE_MORE_BINDING 8  // ... its second half

const float MESH_MAX_LEVEL = 8.0;  // a cloud mesh's tessellation cap (its triangles are split beforehand: vkclouds/scene/meshes.py)

const int MESH_STRIDE = 8;  // floats a cloud-mesh vertex: position, smooth normal, displacement share, edge spacing

#endif
