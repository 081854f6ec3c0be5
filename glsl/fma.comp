#version 450
// FMA throughput micro-benchmark: 8 independent fma chains per invocation, ITER steps each,
// so the noise shader's rate can be stated against what this device's ALUs deliver.
#extension GL_GOOGLE_include_directive : require
#include "fma_contract.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int ITER = 2048;

layout(set = 0, binding = SINK_BINDING) writeonly buffer Sink { float v[]; } sink;
layout(push_constant) uniform Push { FmaPush pc; };  // (glsl/include/fma_contract.glsl)

void main() {
    float x = float(gl_GlobalInvocationID.x) * 1e-7;
    float x0 = x, x1 = x + 0.1, x2 = x + 0.2, x3 = x + 0.3, x4 = x + 0.4, x5 = x + 0.5, x6 = x + 0.6, x7 = x + 0.7;
    for (int i = 0; i < ITER; ++i) {
        x0 = fma(x0, pc.a, pc.b); x1 = fma(x1, pc.a, pc.b); x2 = fma(x2, pc.a, pc.b); x3 = fma(x3, pc.a, pc.b);
        x4 = fma(x4, pc.a, pc.b); x5 = fma(x5, pc.a, pc.b); x6 = fma(x6, pc.a, pc.b); x7 = fma(x7, pc.a, pc.b);
    }
    // Written so that no chain can be dropped as dead code.
    sink.v[gl_GlobalInvocationID.x] = x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7;
}
