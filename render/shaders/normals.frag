#version 330
// Pass 5: the eye-space normal from the smoothed depth (Green 2010): of the two one-sided
// differences per axis take the smaller one, so silhouettes do not bend the normal.
in vec2 v_uv;
uniform sampler2D u_depth;
uniform vec2 u_tan_half;  // tan of half the field of view, x and y
layout(location = 0) out vec4 out_normal;    // view space; w = 1 where fluid

vec3 eye_position(ivec2 p, float z) {
    vec2 ndc = (vec2(p) + 0.5) / vec2(textureSize(u_depth, 0)) * 2.0 - 1.0;
    return vec3(ndc * u_tan_half * z, -z);
}

float depth_at(ivec2 p) {
    ivec2 size = textureSize(u_depth, 0);
    if (p.x < 0 || p.y < 0 || p.x >= size.x || p.y >= size.y) return 0.0;
    return texelFetch(u_depth, p, 0).r;
}

vec3 difference(ivec2 p, vec3 centre, ivec2 step) {
    float zf = depth_at(p + step), zb = depth_at(p - step);
    vec3 fwd = zf > 0.0 ? eye_position(p + step, zf) - centre : vec3(0.0);
    vec3 bwd = zb > 0.0 ? centre - eye_position(p - step, zb) : vec3(0.0);
    if (zf <= 0.0) return bwd;
    if (zb <= 0.0) return fwd;
    return abs(fwd.z) < abs(bwd.z) ? fwd : bwd;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float z = depth_at(p);
    if (z <= 0.0) { out_normal = vec4(0.0); return; }
    vec3 c = eye_position(p, z);
    vec3 dx = difference(p, c, ivec2(1, 0));
    vec3 dy = difference(p, c, ivec2(0, 1));
    vec3 n = cross(dx, dy);
    n = dot(n, n) > 0.0 ? normalize(n) : vec3(0.0, 0.0, 1.0);
    if (dot(n, -c) < 0.0) n = -n;
    out_normal = vec4(n, 1.0);
}
