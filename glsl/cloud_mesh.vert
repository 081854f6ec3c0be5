#version 450
// Cloud-material world meshes (vkclouds/scene/meshes.py: welded, world space): a patch a
// triangle, passed through to the tessellation control.
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;  // the welded smooth normal: the displacement's direction
layout(location = 2) in vec2 share;  // the object's share of clouds.displacement, the vertex's edge spacing (m)
layout(location = 0) out vec3 v_world;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_share;

void main() {
    v_world = position;
    v_normal = normal;
    v_share = share;
}
