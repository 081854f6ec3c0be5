#version 450
// Cloud sea fragments: the vertices' light (glsl/include/sea_shade.glsl), the top side's or,
// where the camera looks at the sea from below, the underside's.
layout(location = 0) in vec3 e_top;
layout(location = 1) in vec3 e_under;
layout(location = 0) out vec4 color;

void main() {
    color = vec4(gl_FrontFacing ? e_under : e_top, 1.0);
}
