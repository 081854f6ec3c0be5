#version 450
// Cloud meshes' fragments: the sea's light (glsl/include/sea_shade.glsl) with a normal bent by
// the noise's gradient over the welded surface and the layers' occlusion, both at the point the
// fragment was moved from; near the sea's surface they blend into the sea's own, so a puff
// sitting in the sea has no seam at its waterline; then the objects' fog. Those two, and the
// first layer's light, come from the vertices (glsl/include/mesh_shade.glsl).
#extension GL_GOOGLE_include_directive : require
#define TAPS_MAY_SKIP  // a fragment stage: the aperiodic lookup taps only the hexagons it needs (glsl/include/tiles.glsl)
#include "frame.glsl"
#include "sea_shade.glsl"
#include "mesh.glsl"
#include "mesh_shade.glsl"
#include "aov.glsl"

layout(location = 0) in vec3 e_world;
layout(location = 1) in vec3 e_base;
layout(location = 2) in vec3 e_normal;
layout(location = 3) in vec4 e_sea;
layout(location = 4) in vec2 e_blend;
layout(location = 5) in vec4 e_light;  // the first layer's bend and log occlusion
layout(location = 0) out vec4 color;

void main() {
    vec3 n = normalize(e_normal);
    vec3 to_eye = frame.camera_pos - e_world;
    if (AOV != 0) {
        // the face's normal on its outward side (the mesh's triangles wind counter-clockwise seen
        // from outside, as glTF's): the inside seen through a crack faces away from the camera
        vec3 f = facing_normal(e_world);
        bool outside = gl_FrontFacing != (frame.mirrored > 0.5);
        color = aov_value(e_world, outside ? f : -f, vec4(0.0, 0.0, 1.0, 0.0));
        return;
    }
    if (dot(n, to_eye) < 0.0) n = -n;  // an open mesh seen from inside
    float dist = length(to_eye);
    // the first layer (the big puffs) from the vertices (mesh_shade.glsl), the finer ones here
    // (unless VERTEX_LIGHT: all from the vertices)
    vec3 bend = e_light.xyz;
    float log_occ = e_light.w;
    if (!VERTEX_LIGHT && LAYER_COUNT > 1) mesh_layer_light(1, e_base, n, band_px_weight(frame.layers[1].w, dist, LIGHT_BAND), bend, log_occ);
    if (!VERTEX_LIGHT && LAYER_COUNT > 2) mesh_layer_light(2, e_base, n, band_px_weight(frame.layers[2].w, dist, LIGHT_BAND), bend, log_occ);
    if (!VERTEX_LIGHT && LAYER_COUNT > 3) mesh_layer_light(3, e_base, n, band_px_weight(frame.layers[3].w, dist, LIGHT_BAND), bend, log_occ);
    vec3 lit_n = normalize(n + bend);
    float occ = exp(log_occ);
    // within frame.fog_band above the sea's surface, the sea's own light takes over
    lit_n = normalize(mix(lit_n, normalize(e_sea.xyz), e_blend.x));
    occ = mix(occ, e_sea.w, e_blend.x);
    vec3 lit = sea_light(lit_n, occ, vec2(0.0), 1.0);
    color = vec4(mix(lit, frame.fog_color, e_blend.y) * frame.exposure, 1.0);
}
