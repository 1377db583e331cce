#version 330
// Control curves over the shaded frame: coverage from the pixel's distance to the segment (round
// ends, a one-pixel antialiased edge); where the fluid or an opaque surface lies in front by more
// than u_depth_bias the curve is drawn at u_hidden_opacity. Blended over the beauty, alpha kept.
uniform sampler2D u_fluid_depth;   // smoothed eye depth, 0 = none
uniform sampler2D u_opaque_depth;  // eye depth, 0 = none
uniform float u_half_width_px;
uniform float u_depth_bias;        // m
uniform float u_hidden_opacity;
in float v_depth;
in vec3 v_color;
flat in vec2 v_a_px;
flat in vec2 v_b_px;
layout(location = 0) out vec4 out_color;

void main() {
    vec2 p = gl_FragCoord.xy;
    vec2 ab = v_b_px - v_a_px;
    float t = dot(ab, ab) > 0.0 ? clamp(dot(p - v_a_px, ab) / dot(ab, ab), 0.0, 1.0) : 0.0;
    float dist = length(p - (v_a_px + t * ab));
    float alpha = clamp(u_half_width_px + 0.5 - dist, 0.0, 1.0);
    ivec2 texel = ivec2(p);
    float zf = texelFetch(u_fluid_depth, texel, 0).r;
    float zo = texelFetch(u_opaque_depth, texel, 0).r;
    float limit = v_depth - u_depth_bias;
    if ((zf > 0.0 && zf < limit) || (zo > 0.0 && zo < limit)) alpha *= u_hidden_opacity;
    if (alpha <= 0.0) discard;
    out_color = vec4(v_color, alpha);
}
