#version 450
// Far patches of the 1 m level, where every edge would get tessellation level 1: the same two
// triangles the tessellator would make, morphed and displaced by the same functions (sea.glsl),
// without llvmpipe's per-patch tessellation cost. The CPU picks these patches with a margin, so
// the tessellated neighbours give the shared edges level 1 too and no crack opens.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec2 e_plane;
layout(location = 1) out vec2 e_bend;
layout(location = 2) out float e_occlusion;
layout(location = 3) out vec2 e_fog;
layout(location = 4) out vec3 e_first;
layout(location = 5) out float e_pixel;

void main() {
    vec2 g = corner + frame.plane_origin;
    vec3 p = sea_vertex(g, 1.0, frame.rings[0].w, 0.0, e_plane, e_bend, e_occlusion, e_first, e_pixel);
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
