#version 330
// One triangle covering the screen; no vertex buffer (gl_VertexID 0..2).
// u_layer_z: the triangle's depth (NDC), for programs that run on one depth layer of a mask
uniform float u_layer_z;
out vec2 v_uv;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    v_uv = p;
    gl_Position = vec4(p * 2.0 - 1.0, u_layer_z, 1.0);
}
