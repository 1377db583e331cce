#version 330
// Ellipsoid splat: a point sprite around the bounding sphere; the fragment intersects the
// ellipsoid {x : |M^-1 (x - c)| = 1}, M's columns being the semi-axes.
#include "sprite_common.glsl"
in vec3 in_center;
in vec3 in_axis0;    // semi-axes in world space (direction x length)
in vec3 in_axis1;
in vec3 in_axis2;
in vec3 in_tint;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform bool u_ortho;
const float MAX_GROW = 8.0;  // sprites of splats at grazing angles stay bounded
flat out mat3 v_inv;     // view space -> unit sphere space
flat out float v_radius; // volume-equivalent radius
flat out vec3 v_tint;

void main() {
    mat3 m = mat3(u_view) * mat3(in_axis0, in_axis1, in_axis2);
    float rb = max(length(in_axis0), max(length(in_axis1), length(in_axis2)));
    vec3 c = (u_view * vec4(in_center, 1.0)).xyz;
    float grow = 1.0;
    if (!u_ortho) {
        float d2 = dot(c, c);
        grow = min(sqrt(d2 / max(d2 - rb * rb, 1e-12)) * sqrt(d2) / max(-c.z, 1e-6), MAX_GROW);
    }
    emit_sprite(c, rb * grow, u_proj, u_ortho);
    v_inv = inverse(m);
    v_radius = pow(abs(determinant(m)), 1.0 / 3.0);
    v_tint = in_tint;
    // a splat reaching the eye plane would cover the whole view: drop it (outside the clip box)
    if (!u_ortho && -c.z < rb) gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
}
