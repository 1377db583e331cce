#version 330
// Sphere impostor: one point sprite per particle; the fragment casts a ray.
#include "sprite_common.glsl"
in vec3 in_center;   // world position
in float in_radius;  // render radius (m)
in vec3 in_tint;     // linear RGB
uniform mat4 u_view;
uniform mat4 u_proj;
uniform bool u_ortho;
const float MAX_GROW = 8.0;  // sprites of splats at grazing angles stay bounded
flat out float v_radius;
flat out vec3 v_tint;

void main() {
    vec3 c = (u_view * vec4(in_center, 1.0)).xyz;
    float grow = 1.0;
    if (!u_ortho) {
        // seen from nearby a sphere covers more than its radius (the silhouette cone), and more
        // again off the view axis: grow the sprite so the fragment's ray cast is never clipped
        float d2 = dot(c, c);
        grow = min(sqrt(d2 / max(d2 - in_radius * in_radius, 1e-12)) * sqrt(d2) / max(-c.z, 1e-6), MAX_GROW);
    }
    emit_sprite(c, in_radius * grow, u_proj, u_ortho);
    v_radius = in_radius;
    v_tint = in_tint;
    // a splat reaching the eye plane would cover the whole view: drop it (outside the clip box)
    if (!u_ortho && -c.z < in_radius) gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
}
