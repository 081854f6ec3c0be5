// The seed's displaceStuff, summed over the layers: shared by the tessellation evaluation
// shader and the vertex shader of the far patches, so both move a shared vertex identically.
#ifndef VKCLOUDS_DISPLACE_GLSL
#define VKCLOUDS_DISPLACE_GLSL

const vec3 T = vec3(1.0, 0.0, 0.0);   // world tangent of the plane
const vec3 B = vec3(0.0, 0.0, -1.0);  // world binormal (T x B = N)
const vec3 N = vec3(0.0, 1.0, 0.0);

// The noise is looked up in world space and scrolled through time, so it moves *through* the
// surface; taps along the tangent and binormal bend the tangent-space normal; occlusion darkens
// the crevices; the point is pushed in by the volume's measured mean and out by the sample,
// along the new normal.
void displace(inout vec3 p, out vec3 normal, out float occlusion) {
    vec3 local_normal = vec3(0.0, 0.0, 1.0);
    normal = N;
    occlusion = 1.0;
    float mean = frame.noise_mean;
    for (int i = 0; i < LAYER_COUNT; ++i) {
        float tile = frame.layers[i].x;
        float disp = frame.layers[i].y;
        float bump = frame.layers[i].z;
        vec3 uvw = p * 0.01 * frame.tiling * tile + frame.time * frame.scroll;
        float d = textureLod(noise_volume, uvw, 0.0).r;
        float d_t = textureLod(noise_volume, uvw + T * 0.05, 0.0).r;
        float d_b = textureLod(noise_volume, uvw + B * 0.05, 0.0).r;
        float inv_tile = 1.0 / tile;
        local_normal.xy += vec2(d - d_t, d - d_b) * bump * inv_tile;
        occlusion *= pow(max(d, 1e-4), inv_tile);
        normal = normalize(T * local_normal.x + B * local_normal.y + N * local_normal.z);
        p += normal * (d - mean) * disp * inv_tile;
    }
}

#endif
