#version 330
// Pass 6/7b/8: the composite. Fluid pixels: Blinn-Phong key light with a shadow map, Phong local
// lights (seed §3.6.3), Fresnel (Schlick) between environment reflection and the body, the body
// mixing what lies behind (Beer-Lambert, exp(-absorption x thickness)) with the lit tint, plus the
// translucent-shadow-map term. Collider pixels: Lambert with the same shadow. Output: linear RGB.
#include "optics.glsl"
in vec2 v_uv;

uniform sampler2D u_fluid_depth;    // smoothed eye depth, 0 = none
uniform sampler2D u_fluid_normal;   // view space
uniform sampler2D u_fluid_position; // view space
uniform sampler2D u_thickness;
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
uniform vec3 u_sigma_a;
uniform vec3 u_sigma_s;
uniform float u_tsm_strength;

layout(location = 0) out vec4 out_color;

const float PI = 3.14159265;
const float GOLDEN_ANGLE = 2.39996323;

// Normal-offset lookup (Holbert 2011): the receiver is the smoothed surface, the shadow map holds
// the raw splats, whose bumps stand out of it; seen from a light nearly along a column of splats
// the smoothed point lies inside them and would shadow itself in dots, one per particle layer.
float key_visibility(vec3 world, vec3 normal_view) {
    if (!u_shadow_on) return 1.0;
    world += mat3(u_view_inv) * normal_view * u_shadow_normal_offset;
    vec4 lv = u_shadow_view * vec4(world, 1.0);
    vec4 clip = u_shadow_proj * lv;
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    vec2 texel = 1.0 / vec2(textureSize(u_shadow_map, 0));
    float lit = 0.0;
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j) {  // 3x3 percentage-closer filtering
            float occluder = texture(u_shadow_map, uv + vec2(i, j) * texel).r;
            lit += (occluder <= 0.0 || -lv.z <= occluder + u_shadow_bias) ? 1.0 : 0.0;
        }
    return 1.0 - u_shadow_strength * (1.0 - lit / 9.0);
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
    for (int i = 0; i < u_tsm_samples; ++i) {  // Vogel disc: even cover with few taps
        float r = sqrt((float(i) + 0.5) / float(u_tsm_samples)) * radius_px / res;
        float a = float(i) * GOLDEN_ANGLE;
        vec2 q = uv + r * vec2(cos(a), sin(a));
        vec4 entry = texture(u_tsm_position, q);
        if (entry.w < 0.5) continue;
        vec3 E = texture(u_tsm_irradiance, q).rgb;
        sum += E * dipole_rd(length(world - entry.xyz), u_sigma_a, u_sigma_s, u_ior) * tap_area;
    }
    return u_tsm_strength * sum / PI;
}

vec3 shade_opaque(ivec2 p) {
    float z = texelFetch(u_opaque_depth, p, 0).r;
    vec2 ndc = (vec2(p) + 0.5) / vec2(textureSize(u_opaque_depth, 0)) * 2.0 - 1.0;
    vec3 pos = vec3(ndc * u_tan_half * z, -z);
    vec3 n = normalize(texelFetch(u_opaque_normal, p, 0).xyz);
    vec3 albedo = texelFetch(u_opaque_albedo, p, 0).rgb;
    vec3 world = (u_view_inv * vec4(pos, 1.0)).xyz;
    vec3 diffuse, specular;
    direct_light(pos, n, normalize(-pos), key_visibility(world, n), diffuse, specular);
    return albedo * diffuse;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float zf = texelFetch(u_fluid_depth, p, 0).r;
    float zo = texelFetch(u_opaque_depth, p, 0).r;
    bool has_opaque = zo > 0.0;
    bool has_fluid = zf > 0.0 && (!has_opaque || zf < zo);
    vec3 behind = has_opaque ? shade_opaque(p) : u_background;
    if (!has_fluid) { out_color = vec4(behind * (has_opaque ? u_exposure : 1.0), 1.0); return; }

    vec3 pos = texelFetch(u_fluid_position, p, 0).xyz;
    vec3 n = normalize(texelFetch(u_fluid_normal, p, 0).xyz);
    vec3 v = normalize(-pos);
    vec3 world = (u_view_inv * vec4(pos, 1.0)).xyz;
    vec4 tint_acc = texture(u_tint, v_uv);  // thickness and tint may be stored at a lower resolution
    vec3 tint = tint_acc.a > 0.0 ? tint_acc.rgb / tint_acc.a : vec3(1.0);
    float thickness = texture(u_thickness, v_uv).r;

    vec3 diffuse, specular;
    direct_light(pos, n, v, key_visibility(world, n), diffuse, specular);
    vec3 transmit = exp(-u_absorption * thickness);
    vec3 body = behind * transmit + tint * diffuse * (1.0 - transmit) + tint * translucency(world);
    float F = fresnel_schlick(dot(n, v), fresnel_f0(u_ior));
    vec3 color = (1.0 - F) * body + F * environment(reflect(-v, n)) + u_specular * specular;
    out_color = vec4(color * u_exposure, 1.0);
}
