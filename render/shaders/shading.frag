#version 330
// Pass 6/7b/8: the composite. Fluid pixels: Blinn-Phong key light with a shadow map, Phong local
// lights (seed §3.6.3), Fresnel (Schlick) between environment reflection and the body, the body
// mixing what lies behind (Beer-Lambert, exp(-absorption x thickness)) with the lit tint, plus the
// translucent-shadow-map term. Collider pixels: Lambert with the same shadow. Output: linear RGB.
#include "optics.glsl"
in vec2 v_uv;

uniform sampler2D u_fluid_depth;    // smoothed eye depth, 0 = none
uniform sampler2D u_fluid_normal;   // view space
uniform sampler2D u_thickness;
uniform sampler2D u_thickness_interior;  // the interior particles' share, at a lower resolution
uniform sampler2D u_tint_interior;
uniform sampler2D u_tint;           // rgb x w, w
uniform sampler2D u_opaque_depth;
uniform sampler2D u_opaque_normal;
uniform sampler2D u_opaque_albedo;
uniform vec2 u_tan_half;
uniform mat4 u_view_inv;

uniform vec3 u_key_dir;             // view space, the way the light travels
uniform vec3 u_key_radiance;
uniform bool u_shadow_on;
uniform sampler2D u_shadow_map;     // eye depth seen from the key light, 0 = nothing
uniform mat4 u_shadow_view;
uniform mat4 u_shadow_proj;
uniform float u_shadow_bias;        // m
uniform float u_shadow_normal_offset; // m: receivers look up the map this far out along their normal
uniform float u_shadow_strength;
uniform int u_shadow_filter_radius; // PCF texels each side (0: one bilinear comparison); -1: no filter

#define MAX_POINT_LIGHTS 4
uniform int u_point_count;
uniform vec3 u_point_pos[MAX_POINT_LIGHTS];        // view space
uniform vec3 u_point_intensity[MAX_POINT_LIGHTS];

uniform float u_ior;
uniform float u_specular;
uniform float u_shininess;
uniform vec3 u_absorption;          // 1/m
uniform vec3 u_ambient;
uniform vec3 u_sky;
uniform vec3 u_ground;
uniform vec3 u_background;
uniform float u_exposure;

uniform bool u_tsm_on;
uniform sampler2D u_tsm_irradiance;
uniform sampler2D u_tsm_position;   // world, w = 1 where covered
uniform mat4 u_tsm_view_proj;
uniform vec3 u_tsm_light_pos;       // world
uniform float u_tsm_texel_scale;    // texel width per metre of distance from the light
uniform float u_tsm_filter_radius;  // m
uniform int u_tsm_samples;
uniform vec2 u_tsm_disc[128];       // the gather's taps on the unit disc (a Vogel spiral, from the CPU)
uniform vec3 u_sigma_a;
uniform vec3 u_sigma_s;
uniform float u_tsm_strength;

layout(location = 0) out vec4 out_color;

const float PI = 3.14159265;
// below this the body hides what is behind it: under 1/4096 of it passes, less than one 8-bit
// level even where the background is 16 times over-exposed
const float INVISIBLE_TRANSMITTANCE = 1.0 / 4096.0;

// Normal-offset lookup (Holbert 2011): the receiver is the smoothed surface, the shadow map holds
// the raw splats, whose bumps stand out of it; seen from a light nearly along a column of splats
// the smoothed point lies inside them and would shadow itself in dots, one per particle layer.
// Percentage-closer filtering (Reeves et al. 1987) over (2r + 1)^2 bilinearly weighted comparisons,
// gathered as the (2r + 2)^2 texels they touch: edge texels weigh the lookup's fraction, inner 1.
bool lit_by(ivec2 t, float receiver) {
    float occluder = texelFetch(u_shadow_map, clamp(t, ivec2(0), textureSize(u_shadow_map, 0) - 1), 0).r;
    return occluder <= 0.0 || receiver <= occluder + u_shadow_bias;
}

float key_visibility(vec3 world, vec3 normal_view) {
    if (!u_shadow_on) return 1.0;
    world += mat3(u_view_inv) * normal_view * u_shadow_normal_offset;
    vec4 lv = u_shadow_view * vec4(world, 1.0);
    vec4 clip = u_shadow_proj * lv;
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    vec2 st = uv * vec2(textureSize(u_shadow_map, 0));
    float receiver = -lv.z;
    int r = u_shadow_filter_radius;
    if (r < 0) return lit_by(ivec2(st), receiver) ? 1.0 : 1.0 - u_shadow_strength;
    st -= 0.5;  // texel centres
    ivec2 base = ivec2(floor(st));
    vec2 f = st - floor(st);
    float lit = 0.0;
    for (int j = -r; j <= r + 1; ++j) {
        float wy = j == -r ? 1.0 - f.y : (j == r + 1 ? f.y : 1.0);
        for (int i = -r; i <= r + 1; ++i) {
            float wx = i == -r ? 1.0 - f.x : (i == r + 1 ? f.x : 1.0);
            lit += lit_by(base + ivec2(i, j), receiver) ? wx * wy : 0.0;
        }
    }
    float taps = float(2 * r + 1);
    return 1.0 - u_shadow_strength * (1.0 - lit / (taps * taps));
}

vec3 environment(vec3 dir_view) {
    float up = (mat3(u_view_inv) * dir_view).y;
    return mix(u_ground, u_sky, 0.5 + 0.5 * up);
}

// Diffuse and specular from the key light and the local lights, at view-space p with normal n.
void direct_light(vec3 p, vec3 n, vec3 v, float visibility, out vec3 diffuse, out vec3 specular) {
    vec3 l = -u_key_dir;
    vec3 h = normalize(l + v);
    diffuse = u_ambient + u_key_radiance * max(dot(n, l), 0.0) * visibility;
    specular = u_key_radiance * pow(max(dot(n, h), 0.0), u_shininess) * visibility;
    for (int i = 0; i < u_point_count; ++i) {
        vec3 L = u_point_pos[i] - p;
        float d2 = dot(L, L);
        vec3 li = L / sqrt(d2);
        vec3 E = u_point_intensity[i] / d2;
        diffuse += E * max(dot(n, li), 0.0);
        specular += E * pow(max(dot(n, normalize(li + v)), 0.0), u_shininess);
    }
}

// Dachsbacher & Stamminger 2003: gather the irradiance samples of the translucent shadow map
// around the exit point's projection, weighted by the dipole profile R_d(|x_out - x_in|).
vec3 translucency(vec3 world) {
    if (!u_tsm_on) return vec3(0.0);
    vec4 clip = u_tsm_view_proj * vec4(world, 1.0);
    if (clip.w <= 0.0) return vec3(0.0);
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    float res = float(textureSize(u_tsm_position, 0).x);
    float texel_m = length(world - u_tsm_light_pos) * u_tsm_texel_scale;  // metres per texel
    float radius_px = u_tsm_filter_radius / texel_m;
    float tap_area = PI * radius_px * radius_px / float(u_tsm_samples) * texel_m * texel_m;
    vec3 sum = vec3(0.0);
    Dipole profile = dipole_setup(u_sigma_a, u_sigma_s, u_ior);
    ivec2 last = textureSize(u_tsm_position, 0) - 1;
    for (int i = 0; i < u_tsm_samples; ++i) {  // Vogel disc: even cover with few taps
        // nearest texel, clamped to the edge (the map's own sampling, without the filter unit)
        ivec2 q = clamp(ivec2(floor((uv + u_tsm_disc[i] * radius_px / res) * res)), ivec2(0), last);
        vec4 entry = texelFetch(u_tsm_position, q, 0);
        if (entry.w < 0.5) continue;
        vec3 E = texelFetch(u_tsm_irradiance, q, 0).rgb;
        sum += E * dipole_rd(length(world - entry.xyz), profile) * tap_area;
    }
    return u_tsm_strength * sum / PI;
}

float body_thickness() { return texture(u_thickness, v_uv).r + texture(u_thickness_interior, v_uv).r; }

vec3 eye_position(ivec2 p, float z) {
    vec2 ndc = (vec2(p) + 0.5) / vec2(textureSize(u_opaque_depth, 0)) * 2.0 - 1.0;
    return vec3(ndc * u_tan_half * z, -z);
}

vec3 shade_opaque(ivec2 p) {
    vec3 pos = eye_position(p, texelFetch(u_opaque_depth, p, 0).r);
    vec3 n = normalize(texelFetch(u_opaque_normal, p, 0).xyz);
    vec3 albedo = texelFetch(u_opaque_albedo, p, 0).rgb;
    vec3 world = (u_view_inv * vec4(pos, 1.0)).xyz;
    vec3 diffuse, specular;
    direct_light(pos, n, normalize(-pos), key_visibility(world, n), diffuse, specular);
    return albedo * diffuse;
}

// Pixel classes. The mask program writes each pixel's class as its depth; each class's program then
// runs on its own pixels only, the others rejected by the early depth test. llvmpipe runs both sides
// of every branch, so one program for all pixels would pay for the wax's lighting on the background.
#define CLASS_BACKGROUND 0   // nothing in front of the background
#define CLASS_COLLIDER 1     // a collider, no wax in front of it
#define CLASS_SEE_THROUGH 2  // wax through which what is behind it shows
#define CLASS_WAX 3          // wax that hides what is behind it
#define MASK_PASS -1         // SHADING_PASS of the mask program

float class_depth(int c) { return 0.125 * float(c + 1); }  // each class its own exact (binary) depth

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float zf = texelFetch(u_fluid_depth, p, 0).r;
    float zo = texelFetch(u_opaque_depth, p, 0).r;
    bool has_opaque = zo > 0.0;
    float coverage = (zf > 0.0 || has_opaque) ? 1.0 : 0.0;  // the EXR's alpha
#if SHADING_PASS == MASK_PASS
    bool has_fluid = zf > 0.0 && (!has_opaque || zf < zo);
    // what lies behind is shaded only where it shows through the body
    vec3 transmit = exp(-u_absorption * body_thickness());
    bool shows = max(transmit.r, max(transmit.g, transmit.b)) > INVISIBLE_TRANSMITTANCE;
    int surround = has_opaque ? CLASS_COLLIDER : CLASS_BACKGROUND;
    gl_FragDepth = class_depth(!has_fluid ? surround : (shows ? CLASS_SEE_THROUGH : CLASS_WAX));
    out_color = vec4(0.0);
#elif SHADING_PASS == CLASS_BACKGROUND
    out_color = vec4(u_background, coverage);
#elif SHADING_PASS == CLASS_COLLIDER
    out_color = vec4(shade_opaque(p) * u_exposure, coverage);
#else
    vec3 pos = eye_position(p, zf);
    vec3 n = normalize(texelFetch(u_fluid_normal, p, 0).xyz);
    vec3 v = normalize(-pos);
    vec3 world = (u_view_inv * vec4(pos, 1.0)).xyz;
    // thickness and tint may be stored at lower resolutions
    vec4 tint_acc = texture(u_tint, v_uv) + texture(u_tint_interior, v_uv);
    vec3 tint = tint_acc.a > 0.0 ? tint_acc.rgb / tint_acc.a : vec3(1.0);
    vec3 transmit = exp(-u_absorption * body_thickness());
#if SHADING_PASS == CLASS_SEE_THROUGH
    vec3 behind = has_opaque ? shade_opaque(p) : u_background;
#else
    vec3 behind = vec3(0.0);
#endif
    vec3 diffuse, specular;
    direct_light(pos, n, v, key_visibility(world, n), diffuse, specular);
    vec3 body = behind * transmit + tint * diffuse * (1.0 - transmit) + tint * translucency(world);
    float F = fresnel_schlick(dot(n, v), fresnel_f0(u_ior));
    vec3 color = (1.0 - F) * body + F * environment(reflect(-v, n)) + u_specular * specular;
    out_color = vec4(color * u_exposure, coverage);
#endif
}
