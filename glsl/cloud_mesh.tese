#version 450
// Cloud meshes' tessellation evaluation: the point of the triangle (on an edge: from the edge's
// two ends alone, in one order: glsl/include/mesh.glsl), moved along the welded normal by the
// band-limited noise.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "mesh.glsl"
#include "mesh_shade.glsl"

layout(triangles, equal_spacing, cw) in;  // (cw: the direct path's winding, its patches' own, in Vulkan's tessellation domain)
layout(location = 0) in vec3 c_world[];
layout(location = 1) in vec3 c_normal[];
layout(location = 2) in vec2 c_share[];  // share, spacing
layout(location = 0) out vec3 e_world;  // the displaced point
layout(location = 1) out vec3 e_base;  // the welded surface's point it was moved from
layout(location = 2) out vec3 e_normal;
layout(location = 3) out vec4 e_sea;  // the sea's light normal and occlusion here (mesh_shade.glsl)
layout(location = 4) out vec2 e_blend;  // the sea's share of the light, the fog
layout(location = 5) out vec4 e_light;  // the first layer's bend and log occlusion (mesh_shade.glsl)  // the welded normal there

void main() {
    vec3 c = gl_TessCoord;
    vec3 p, n;
    float spacing;
    int k = c.x == 0.0 ? 0 : (c.y == 0.0 ? 1 : (c.z == 0.0 ? 2 : -1));
    if (k >= 0) {  // on edge k (between the corners k + 1 and k + 2)
        int a = (k + 1) % 3, b = (k + 2) % 3;
        float level = gl_TessLevelOuter[k];
        p = mesh_edge_point(c_world[a], c_world[b], c[b], level);
        n = mesh_edge_point(c_normal[a], c_normal[b], c[b], level);
        spacing = mesh_edge_point(vec3(c_share[a].y), vec3(c_share[b].y), c[b], level).x;
        // (ordered by themselves: as canonical for the pair as the positions' order)
    } else {
        p = c.x * c_world[0] + c.y * c_world[1] + c.z * c_world[2];
        n = c.x * c_normal[0] + c.y * c_normal[1] + c.z * c_normal[2];
        spacing = c.x * c_share[0].y + c.y * c_share[1].y + c.z * c_share[2].y;
    }
    n = normalize(n);
    float dist = distance(p, frame.camera_pos);
    float h = mesh_height(p, dist, mesh_cell(dist, spacing), c_share[0].x);
    vec3 q = p + n * h;
    e_world = q;
    e_base = p;
    e_normal = n;
    mesh_surroundings(q, e_sea, e_blend);
    e_light = mesh_vertex_light(e_base, e_normal, distance(q, frame.camera_pos));
    gl_Position = frame.view_proj * vec4(q, 1.0);
}
