#version 450
// Cloud plane tessellation evaluation: the seed's displaceStuff per layer. The noise is looked up
// in world space and scrolled through time, so it moves *through* the surface; taps along the
// tangent and binormal bend the tangent-space normal; occlusion darkens the crevices; the vertex
// is pushed in by the volume's measured mean and out by the sample, along the new normal.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(quads, fractional_odd_spacing, ccw) in;
layout(location = 0) in vec3 c_world[];
layout(location = 0) out vec3 e_world;
layout(location = 1) out vec3 e_normal;
layout(location = 2) out float e_occlusion;

const vec3 T = vec3(1.0, 0.0, 0.0);   // world tangent of the plane
const vec3 B = vec3(0.0, 0.0, -1.0);  // world binormal (T x B = N)
const vec3 N = vec3(0.0, 1.0, 0.0);

void main() {
    vec2 uv = gl_TessCoord.xy;
    // exact on shared edges: mix(x, y, 0) = x and mix(x, y, 1) = y
    vec3 p = mix(mix(c_world[0], c_world[1], uv.x), mix(c_world[3], c_world[2], uv.x), uv.y);
    vec3 local_normal = vec3(0.0, 0.0, 1.0);
    vec3 normal = N;
    float occlusion = 1.0;
    float mean = frame.tiling.w;
    int layers = int(frame.scroll.w);
    for (int i = 0; i < layers; ++i) {
        float tile = frame.layers[i].x;
        float disp = frame.layers[i].y;
        float bump = frame.layers[i].z;
        vec3 uvw = p * 0.01 * frame.tiling.xyz * tile + frame.camera.w * frame.scroll.xyz;
        float d = textureLod(noise_volume, uvw, 0.0).r;
        float d_t = textureLod(noise_volume, uvw + T * 0.05, 0.0).r;
        float d_b = textureLod(noise_volume, uvw + B * 0.05, 0.0).r;
        float inv_tile = 1.0 / tile;
        local_normal.xy += vec2(d - d_t, d - d_b) * bump * inv_tile;
        occlusion *= pow(max(d, 1e-4), inv_tile);
        normal = normalize(T * local_normal.x + B * local_normal.y + N * local_normal.z);
        p += normal * (d - mean) * disp * inv_tile;
    }
    e_world = p;
    e_normal = normal;
    e_occlusion = occlusion;
    gl_Position = frame.view_proj * vec4(p, 1.0);
}
