#version 450
// Background clouds: camera-facing billboards on a ring around the horizon that follows the
// camera (like the sky). Pushed to just in front of the far plane, so they never draw in front
// of the world: world geometry always has a smaller depth and wins the depth test.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "hash.glsl"

layout(location = 0) out vec2 b_uv;          // -1..1 across, -1..1 up
layout(location = 1) out flat int b_index;
layout(location = 2) out vec3 b_dir;         // from the camera

void main() {
    int i = gl_VertexIndex / 6;
    int k = gl_VertexIndex % 6;
    const vec2 corners[6] = vec2[](vec2(-1, -1), vec2(1, -1), vec2(1, 1), vec2(-1, -1), vec2(1, 1), vec2(-1, 1));
    vec2 c = corners[k];
    float count = max(frame.bg_count, 1.0);
    vec3 jitter = vec3(pcg3d(uvec3(i, uint(frame.bg_seed), 7u)) >> 8u) * (1.0 / 16777216.0);
    float spacing = 6.2831853 / count;
    float a = frame.bg_azimuth + float(i) * spacing + (jitter.x - 0.5) * min(0.6 * spacing, 0.3);
    float dist = frame.bg_distance * (0.85 + 0.3 * jitter.y);
    float width = frame.bg_size * (0.7 + 0.6 * jitter.z);
    vec3 dir = vec3(sin(a), 0.0, -cos(a));
    vec3 right = vec3(cos(a), 0.0, sin(a));
    vec3 centre = vec3(frame.camera_pos.x, frame.plane_height + frame.bg_height + width * 0.25, frame.camera_pos.z) + dir * dist;
    vec3 p = centre + right * (c.x * width * 0.5) + vec3(0.0, 1.0, 0.0) * (c.y * width * 0.25);
    vec4 clip = frame.view_proj * vec4(p, 1.0);
    clip.z = clip.w * 0.9999995;  // depth just below 1: behind everything drawn, in front of the sky
    gl_Position = clip;
    b_uv = c;
    b_index = i;
    b_dir = p - frame.camera_pos;
}
