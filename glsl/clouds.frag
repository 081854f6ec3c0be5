#version 450
// Cloud sea fragments: the light of glsl/include/sea_shade.glsl from the vertices' normal bend
// and occlusion (and, in the far rings' pipeline, the first layer's looked up here), mirrored
// for the underside where the camera looks at the sea from below.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 e_plane;
layout(location = 1) in vec2 e_bend;
layout(location = 2) in float e_occlusion;
layout(location = 3) in vec2 e_fog;
layout(location = 4) in vec3 e_first;
layout(location = 5) in float e_pixel;
layout(location = 0) out vec4 color;

void main() {
    vec2 bend = e_bend;
    float occ = e_occlusion;
    if (PIXEL_NOISE) layer_shading(vec3(e_plane.x, frame.plane_height, e_plane.y), e_first, e_pixel, bend, occ);
    vec3 n = bent_normal(bend);
    // seen from below (a back face; a front face where the camera's axes are mirrored): the
    // underside, lit from beneath
    if (gl_FrontFacing != (frame.mirrored > 0.5)) n.y = -n.y;
    color = vec4(sea_light(n, occ, e_fog), 1.0);
}
