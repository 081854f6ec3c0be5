#version 450
// The 1 m level's tessellation evaluation: the point on the patch between its four morphed
// corners, displaced with the band limit of the cell size there (sea.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(quads, fractional_odd_spacing, ccw) in;
layout(location = 0) in vec3 c_world[];
layout(location = 0) out vec2 e_plane;
layout(location = 1) out vec2 e_bend;
layout(location = 2) out float e_occlusion;
layout(location = 3) out vec2 e_fog;

void main() {
    // the patch is the unit square at its min corner (integer metres): exact on shared edges
    vec2 c0 = c_world[0].xz;
    vec2 c[4] = vec2[4](c0, c0 + vec2(1.0, 0.0), c0 + vec2(1.0, 1.0), c0 + vec2(0.0, 1.0));
    float morphs = frame.rings[0].w;
    vec2 m[4];
    float cell[4];
    for (int i = 0; i < 4; ++i) {
        float alpha = morph_alpha(c[i], 1.0, morphs);
        m[i] = morph(c[i], 1.0, alpha);
        cell[i] = exp2(alpha);
    }
    vec2 uv = gl_TessCoord.xy;
    vec2 plane = mix(mix(m[0], m[1], uv.x), mix(m[3], m[2], uv.x), uv.y);
    float size = mix(mix(cell[0], cell[1], uv.x), mix(cell[3], cell[2], uv.x), uv.y);
    vec3 p = vec3(plane.x, frame.plane_height, plane.y);
    sea_point(p, size, e_bend, e_occlusion);
    e_plane = plane;
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
