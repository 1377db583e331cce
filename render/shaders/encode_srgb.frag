#version 330
// Output: linear RGB -> sRGB (IEC 61966-2-1, the same curve as render.output.linear_to_srgb),
// stored in an 8-bit target so the readback is a quarter of the float beauty's bytes.
uniform sampler2D u_beauty;  // linear RGB
layout(location = 0) out vec4 out_srgb;

const float SRGB_LINEAR_END = 0.0031308;  // below: the linear segment
const float SRGB_SLOPE = 12.92;
const float SRGB_SCALE = 1.055;
const float SRGB_OFFSET = 0.055;
const float SRGB_GAMMA = 2.4;

void main() {
    vec3 c = clamp(texelFetch(u_beauty, ivec2(gl_FragCoord.xy), 0).rgb, 0.0, 1.0);
    vec3 curve = SRGB_SCALE * pow(c, vec3(1.0 / SRGB_GAMMA)) - SRGB_OFFSET;
    out_srgb = vec4(mix(curve, SRGB_SLOPE * c, lessThanEqual(c, vec3(SRGB_LINEAR_END))), 1.0);
}
