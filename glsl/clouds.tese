#version 450
// The 1 m level's tessellation evaluation: the point on the patch between its four morphed
// corners, moved up or down with the band limit of the cell size there (sea.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(quads, fractional_odd_spacing, cw) in;
layout(location = 0) in vec3 c_world[];
layout(location = 0) out vec3 e_plane;  // the plane point (x, z) and the height above it
layout(location = 1) out vec2 e_fog;
layout(location = 2) out vec4 e_weights;  // the layers' weights in the light (sea.glsl)
layout(location = 3) out vec4 e_left;  // ... and in the relief this level leaves out (none: it is lit at its own point)
layout(location = 4) out vec2 e_fields;  // the formations' bend (sea.glsl: formation_at)
layout(location = 5) out vec3 e_shade;  // the sun that reaches the formations, their valley occlusion, the share carried

void corner(vec2 c, float morphs, out vec2 m, out float cell) {
    float alpha;
    m = morph(c, 1.0, morphs, alpha);
    cell = exp2(alpha);
}

void main() {
    // the patch is the unit square at its min corner (integer metres): exact on shared edges
    vec2 c0 = c_world[0].xz;
    float morphs = frame.rings[0].w;
    // the four corners, morphed (no loop: see sea_height in sea.glsl)
    vec4 m01, m23, size;
    corner(c0, morphs, m01.xy, size.x);
    corner(c0 + vec2(1.0, 0.0), morphs, m01.zw, size.y);
    corner(c0 + vec2(1.0, 1.0), morphs, m23.xy, size.z);
    corner(c0 + vec2(0.0, 1.0), morphs, m23.zw, size.w);
    vec2 uv = gl_TessCoord.xy;
    vec2 plane = mix(mix(m01.xy, m01.zw, uv.x), mix(m23.zw, m23.xy, uv.x), uv.y);
    float cell = mix(mix(size.x, size.y, uv.x), mix(size.w, size.z, uv.x), uv.y);
    float dist = distance(vec3(plane.x, frame.plane_height, plane.y), frame.camera_pos);
    Fields f = fields_at(plane, true);
    e_weights = light_weights(plane, f);
    e_left = vec4(0.0);
    e_fields = f.form.yz;
    e_shade = vec3(f.shade, f.carried);
    vec3 p = vec3(plane.x, frame.plane_height + sea_height(plane, dist, cell, f), plane.y);
    e_plane = vec3(plane, p.y - frame.plane_height);
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
