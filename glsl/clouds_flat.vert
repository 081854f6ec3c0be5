#version 450
// The untessellated baseline: the 1 m level as flat triangles, lit by clouds.frag like the sea.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 e_plane;  // the plane point (x, z) and the height above it
layout(location = 1) out vec2 e_fog;
layout(location = 2) out vec4 e_weights;  // the layers' weights in the light (sea.glsl)
layout(location = 3) out vec4 e_left;  // ... and in the relief this level leaves out (all of it: flat)
layout(location = 4) out vec2 e_fields;  // the formations' bend (sea.glsl: formation_at)
layout(location = 5) out vec3 e_shade;  // the sun that reaches the formations, their valley occlusion, the share carried

void main() {
    vec3 p = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
    e_plane = vec3(p.xz, 0.0);
    Fields f = fields_at(p.xz, true);
    e_weights = light_weights(p.xz, f);
    e_left = left_out_weights(p.xz, 1e6, f.cover, e_weights);
    e_fields = f.form.yz;
    e_shade = vec3(f.shade, f.carried);
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
