#version 330
// Control curves: each segment in_a -> in_b becomes one quad, widened in screen space to
// u_reach_px pixels around the segment (beyond both ends too, for round ends and joins). The
// segment is first cut at the near plane, so a curve running past the camera still draws.
in vec3 in_a;       // world, m
in vec3 in_b;
in vec2 in_corner;  // x: 0 at a, 1 at b; y: -1 or +1, the side
in vec3 in_color;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform vec2 u_viewport;   // pixels
uniform float u_near;      // eye depth of the near plane, m
uniform float u_reach_px;  // half width + the antialiasing margin
out float v_depth;         // eye depth, m
out vec3 v_color;
flat out vec2 v_a_px;      // the segment's ends in window pixels (gl_FragCoord space)
flat out vec2 v_b_px;

vec2 to_px(vec4 clip) {
    return (clip.xy / clip.w * 0.5 + 0.5) * u_viewport;
}

void main() {
    vec3 a = (u_view * vec4(in_a, 1.0)).xyz;
    vec3 b = (u_view * vec4(in_b, 1.0)).xyz;
    float near = -u_near * 1.001;  // just inside the near plane
    v_color = in_color;
    if (a.z > near && b.z > near) {  // wholly behind the near plane: no area
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
        v_depth = 0.0;
        v_a_px = vec2(0.0);
        v_b_px = vec2(0.0);
        return;
    }
    if (a.z > near) a = mix(a, b, (near - a.z) / (b.z - a.z));
    if (b.z > near) b = mix(b, a, (near - b.z) / (a.z - b.z));
    vec4 ca = u_proj * vec4(a, 1.0);
    vec4 cb = u_proj * vec4(b, 1.0);
    v_a_px = to_px(ca);
    v_b_px = to_px(cb);
    vec2 d = v_b_px - v_a_px;
    d = dot(d, d) > 1e-12 ? normalize(d) : vec2(1.0, 0.0);  // seen end on: a round dot
    vec2 n = vec2(-d.y, d.x);
    vec4 c = in_corner.x < 0.5 ? ca : cb;
    vec2 px = (in_corner.x < 0.5 ? v_a_px - d * u_reach_px : v_b_px + d * u_reach_px) + n * in_corner.y * u_reach_px;
    v_depth = -(in_corner.x < 0.5 ? a.z : b.z);
    gl_Position = vec4((px / u_viewport * 2.0 - 1.0) * c.w, c.z, c.w);
}
