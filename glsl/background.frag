#version 450
// Background clouds: a puff shape from the noise volume, and a simple light model that lets the
// sun through: brighter where the cloud is thin and the view looks towards the sun
// (Henyey-Greenstein forward scattering), silver edges when back-lit.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "aov.glsl"

layout(location = 0) in vec2 b_uv;
layout(location = 1) in flat int b_index;
layout(location = 2) in vec3 b_dir;
layout(location = 0) out vec4 color;

// The puff shape's offset and contrast, in units of the noise's spread (chosen by eye on the
// default volume: mean 0.854, spread 0.500).
const float PUFF_OFFSET = 0.6827;
const float PUFF_CONTRAST = 1.0860;

float hg(float cos_theta, float g) {
    float g2 = g * g;
    return (1.0 - g2) / pow(1.0 + g2 - 2.0 * g * cos_theta, 1.5);
}

void main() {
    vec3 o = vec3(float(b_index) * 0.371 + frame.bg_seed * 0.013, float(b_index) * 0.173, frame.time * 0.003);
    float n1 = textureLod(noise_volume, o + vec3(b_uv.x * 0.35, b_uv.y * 0.18, 0.0), 0.0).r;
    float n2 = textureLod(noise_volume, o * 1.7 + vec3(b_uv.x * 0.9, b_uv.y * 0.45, 0.31), 0.0).r;
    // the two taps in units of the volume's measured spread about its measured mean (so another
    // volume, seed or cell count shapes the puffs the same way), then the background's own look:
    // about 0 at the low end of the noise, 1 at its top
    float z = ((n1 * 0.7 + n2 * 0.3) - frame.noise_mean) / frame.noise_spread;
    float noise = PUFF_OFFSET + PUFF_CONTRAST * z;
    // a rounded heap with a flatter base
    vec2 q = vec2(b_uv.x, b_uv.y * 1.5 + 0.45);
    float heap = 1.0 - dot(q, q) * 0.55 - max(-b_uv.y - 0.55, 0.0) * 3.0;
    float shape = noise * 0.75 + heap * 0.55 - (1.0 - frame.bg_coverage) * 0.9;
    float alpha = smoothstep(0.35, 0.45, shape) * smoothstep(1.0, 0.82, max(abs(b_uv.x), abs(b_uv.y)));  // never a cut edge
    float thick = smoothstep(0.35, 0.9, shape);  // 0 at the edges, 1 deep inside
    if (alpha <= 0.0) discard;
    if (AOV == AOV_MASK) {  // blended over the sky's nothing: its coverage in g
        color = vec4(0.0, 1.0, 0.0, alpha);
        return;
    }
    if (AOV != 0) discard;  // no depth or normal of their own: pushed to the far plane, they stand for the sky
    vec3 v = normalize(b_dir);
    float cos_theta = dot(v, frame.sun_dir);
    vec3 ambient = frame.sky_ambient * frame.ambient * (0.8 + 0.3 * b_uv.y);
    // lit from above and from the sun's side, darker at the base
    vec3 lit = frame.bg_color * (ambient * 1.2 + frame.sun_color * (0.55 + 0.35 * b_uv.y) * mix(0.6, 1.0, thick));
    float thin = 1.0 - thick;
    vec3 through = frame.sun_color * frame.bg_transmission * hg(cos_theta, frame.bg_phase_g) * 0.08 * thin;
    vec3 silver = frame.sun_color * frame.bg_silver * pow(thin, 3.0) * pow(max(cos_theta, 0.0), 6.0);
    vec3 c = lit + through + silver;
    // their bases melt into the horizon haze
    c = mix(frame.fog_color, c, smoothstep(-1.0, 0.1, b_uv.y) * 0.75 + 0.25);
    color = vec4(c * frame.exposure, alpha);
}
