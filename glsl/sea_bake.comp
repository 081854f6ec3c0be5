#version 450
// The volume bake (vkclouds bake-volume): the height of the cloud sea's surface above a grid of
// plane points, by the function the renderer draws the sea with (glsl/include/sea.glsl's
// sea_height, its formations, coverage and weather map too), at the frame's time. No camera: the
// band limit is the bake's own grid, as a level of that cell has it (a layer with fewer than three
// points a feature fades out), so the volume holds no detail it cannot carry.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea.glsl"

layout(local_size_x = SEA_BAKE_GROUP, local_size_y = SEA_BAKE_GROUP) in;
layout(std430, set = 0, binding = BAKED_BINDING) writeonly buffer Heights { float heights[]; };  // world y of the surface, row-major (z rows of x)
layout(push_constant) uniform Push { SeaBakePush pc; };  // (glsl/include/cloud_contract.glsl)

void main() {
    uvec2 id = gl_GlobalInvocationID.xy;
    if (id.x >= pc.columns || id.y >= pc.rows) return;
    vec2 xz = pc.origin + vec2(id) * pc.step;
    heights[id.y * pc.columns + id.x] = frame.plane_height + sea_height(xz, 0.0, pc.step, fields_at(xz, false));
}
