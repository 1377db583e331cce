#version 330
// Flame: an emissive teardrop on an upright billboard through the flame light, turned to the
// camera, added onto the beauty. The view ray meets the billboard plane at `hit`; in the
// billboard's frame x runs across (half width 1) and y up (half height 1) from the light.
// Whatever lies in front of the plane (fluid or opaque) hides the flame and its glow there.
uniform sampler2D u_fluid_depth;   // smoothed eye depth, 0 = none
uniform sampler2D u_opaque_depth;  // eye depth, 0 = none
uniform vec2 u_tan_half;
uniform vec3 u_center;             // view space: the light
uniform vec3 u_up;                 // view space, unit: world up
uniform vec3 u_right;              // view space, unit
uniform vec3 u_normal;             // view space, unit: towards the camera
uniform float u_half_height;       // m
uniform float u_half_width;        // m
uniform float u_taper;
uniform vec3 u_core;
uniform vec3 u_edge;
uniform vec3 u_base;
uniform float u_radiance;
uniform float u_glow;
uniform float u_glow_radius;       // m
uniform float u_exposure;
layout(location = 0) out vec4 out_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 ndc = (vec2(p) + 0.5) / vec2(textureSize(u_opaque_depth, 0)) * 2.0 - 1.0;
    vec3 rd = normalize(vec3(ndc * u_tan_half, -1.0));
    float t = dot(u_center, u_normal) / dot(rd, u_normal);
    if (!(t > 0.0)) discard;  // the plane is behind the eye, or the ray runs along it
    vec3 hit = t * rd;
    float zf = texelFetch(u_fluid_depth, p, 0).r;
    float zo = texelFetch(u_opaque_depth, p, 0).r;
    if ((zf > 0.0 && zf < -hit.z) || (zo > 0.0 && zo < -hit.z)) discard;
    vec3 local = hit - u_center;
    float x = dot(local, u_right) / u_half_width;
    float y = dot(local, u_up) / u_half_height;
    float w = 1.0 - u_taper * clamp(y, 0.0, 1.0);  // the upper half narrows towards the tip
    float r2 = (x / w) * (x / w) + y * y;
    float body = clamp(1.0 - r2, 0.0, 1.0);
    body *= body;  // a smooth bump: 1 at the centre, 0 with zero slope on the outline r = 1
    vec3 color = mix(u_edge, u_core, body);
    color = mix(color, u_base, clamp(-y, 0.0, 1.0) * (1.0 - body));  // blue towards the bottom edge
    float g = dot(local, local) / (u_glow_radius * u_glow_radius);
    vec3 emitted = u_radiance * body * color + u_glow * exp(-g) * u_core;
    out_color = vec4(emitted * u_exposure, 0.0);
}
