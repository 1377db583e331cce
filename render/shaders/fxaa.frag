#version 330
// Edge anti-aliasing of the composite, after FXAA 3.11 "quality" (Lottes 2011): where the local
// luma contrast marks an edge, find its direction, walk along it both ways to its ends, and move
// the lookup across the edge by the pixel's estimated coverage; one bilinear tap then blends the two
// sides. Alpha (coverage by wax or colliders) is blended with the colour, so it becomes the edge's
// partial coverage. A sub-pixel term blurs single-pixel features in proportion to how much they
// stand out of their 3x3 neighbourhood. The mask program writes each pixel's class (flat or edge)
// as its depth; the copy and the filter programs then run on their own pixels only.
uniform sampler2D u_image;              // linear RGB, alpha = coverage; bilinear filtering
uniform float u_edge_threshold;         // contrast / brightest neighbour below which a pixel stays
uniform float u_edge_threshold_min;     // absolute contrast floor (dark regions stay)
uniform float u_subpixel;               // 0: edges only, 1: full sub-pixel blend
uniform int u_search_steps;             // steps of the walk along an edge, each way
layout(location = 0) out vec4 out_color;

// perceptual luma: the square root of linear luminance is close to the sRGB curve
float luma(vec3 c) { return sqrt(dot(clamp(c, 0.0, 1.0), vec3(0.299, 0.587, 0.114))); }

float luma_at(ivec2 p) {
    return luma(texelFetch(u_image, clamp(p, ivec2(0), textureSize(u_image, 0) - 1), 0).rgb);
}

float luma_uv(vec2 uv) { return luma(textureLod(u_image, uv, 0.0).rgb); }

// FXAA's quality-preset step lengths: single pixels near the centre, then longer strides
float step_length(int i) { return i < 5 ? 1.0 : (i == 5 ? 1.5 : (i < 10 ? 2.0 : (i == 10 ? 4.0 : 8.0))); }

#define CLASS_FLAT 0
#define CLASS_EDGE 1
#define MASK_PASS -1  // FXAA_PASS of the mask program

float class_depth(int c) { return 0.25 * float(c + 1); }

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 centre = texelFetch(u_image, p, 0);
#if FXAA_PASS == CLASS_FLAT
    out_color = centre;
#else
    float m = luma(centre.rgb);
    float n = luma_at(p + ivec2(0, 1)), s = luma_at(p + ivec2(0, -1));
    float e = luma_at(p + ivec2(1, 0)), w = luma_at(p + ivec2(-1, 0));
    float hi = max(m, max(max(n, s), max(e, w)));
    float range = hi - min(m, min(min(n, s), min(e, w)));
#if FXAA_PASS == MASK_PASS
    gl_FragDepth = class_depth(range < max(u_edge_threshold_min, hi * u_edge_threshold) ? CLASS_FLAT : CLASS_EDGE);
    out_color = vec4(0.0);
#else
    vec2 texel = 1.0 / vec2(textureSize(u_image, 0));
    vec2 uv = (vec2(p) + 0.5) * texel;

    float ne = luma_at(p + ivec2(1, 1)), nw = luma_at(p + ivec2(-1, 1));
    float se = luma_at(p + ivec2(1, -1)), sw = luma_at(p + ivec2(-1, -1));
    float average = (2.0 * (n + s + e + w) + ne + nw + se + sw) / 12.0;
    float stand_out = smoothstep(0.0, 1.0, clamp(abs(average - m) / range, 0.0, 1.0));
    float subpixel = stand_out * stand_out * u_subpixel;

    // a horizontal edge changes along y: compare the second differences across rows and columns
    float across_rows = 2.0 * abs(n + s - 2.0 * m) + abs(ne + se - 2.0 * e) + abs(nw + sw - 2.0 * w);
    float across_cols = 2.0 * abs(e + w - 2.0 * m) + abs(ne + nw - 2.0 * n) + abs(se + sw - 2.0 * s);
    bool horizontal = across_rows >= across_cols;
    float toward = horizontal ? n : e;  // the neighbours across the edge, on the + and - sides
    float away = horizontal ? s : w;
    float grad_plus = abs(toward - m), grad_minus = abs(away - m);
    bool plus = grad_plus >= grad_minus;
    float side_luma = 0.5 * (m + (plus ? toward : away));  // the luma halfway across the edge
    float gradient = max(grad_plus, grad_minus);
    vec2 across = (horizontal ? vec2(0.0, texel.y) : vec2(texel.x, 0.0)) * (plus ? 1.0 : -1.0);
    vec2 along = horizontal ? vec2(texel.x, 0.0) : vec2(0.0, texel.y);

    // walk along the edge (on the line between the two pixel rows) until the luma leaves it
    vec2 edge = uv + 0.5 * across;
    vec2 neg = edge - along, pos = edge + along;
    float end_neg = luma_uv(neg) - side_luma, end_pos = luma_uv(pos) - side_luma;
    float quarter = 0.25 * gradient;
    bool done_neg = abs(end_neg) >= quarter, done_pos = abs(end_pos) >= quarter;
    for (int i = 1; i < u_search_steps && !(done_neg && done_pos); ++i) {
        float stride = step_length(i);
        if (!done_neg) { neg -= along * stride; end_neg = luma_uv(neg) - side_luma; done_neg = abs(end_neg) >= quarter; }
        if (!done_pos) { pos += along * stride; end_pos = luma_uv(pos) - side_luma; done_pos = abs(end_pos) >= quarter; }
    }
    float dist_neg = horizontal ? uv.x - neg.x : uv.y - neg.y;
    float dist_pos = horizontal ? pos.x - uv.x : pos.y - uv.y;
    bool nearer_neg = dist_neg < dist_pos;
    // the walk's nearer end must turn the same way as this pixel, or the pixel lies off the ramp
    bool m_below = m - side_luma < 0.0;
    bool good = ((nearer_neg ? end_neg : end_pos) < 0.0) != m_below;
    float offset = good ? 0.5 - min(dist_neg, dist_pos) / (dist_neg + dist_pos) : 0.0;
    out_color = textureLod(u_image, uv + across * max(offset, subpixel), 0.0);
#endif
#endif
}
