#version 450
// Far patches of the 1 m level, where every edge would get tessellation level 1: the same two
// triangles the tessellator would make, morphed and displaced by the same functions (sea.glsl),
// without llvmpipe's per-patch tessellation cost. The CPU picks these patches with a margin, so
// the tessellated neighbours give the shared edges level 1 too and no crack opens.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 e_plane;  // the plane point (x, z) and the height above it
layout(location = 1) out vec2 e_fog;
layout(location = 2) out vec4 e_weights;  // the layers' weights in the light (sea.glsl)
layout(location = 3) out vec4 e_left;  // ... and in the relief this level leaves out
layout(location = 4) out vec2 e_fields;  // the formations' bend (sea.glsl: formation_at)
layout(location = 5) out vec3 e_shade;  // the sun that reaches the formations, their valley occlusion, the share carried

void main() {
    vec2 plane;
    Fields f;
    vec3 p = sea_vertex(corner + frame.plane_origin, 1.0, frame.rings[0].w, plane, e_weights, e_left, f);
    e_fields = f.form.yz;
    e_shade = vec3(f.shade, f.carried);
    e_plane = vec3(plane, p.y - frame.plane_height);
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
