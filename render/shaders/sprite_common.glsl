// Splats are drawn as point sprites: one vertex per particle (llvmpipe shades and bins a point
// far cheaper than the two triangles of a quad). The point square covers the quad the splat
// needs at the centre's depth; the fragment rebuilds its view position from gl_PointCoord.
// Points are clipped by their centre, so they are drawn into a viewport grown by a guard band
// (u_guard = target size / grown size, applied in clip space) and scissored back to the target:
// a splat whose centre lies just off screen still draws its visible part.
uniform vec2 u_target_px;      // the target's size in pixels
uniform vec2 u_guard;          // clip-space scale into the guard-band viewport
uniform float u_max_point_px;  // the driver's largest point size: bigger splats are cut square
flat out vec3 v_center;        // view space
flat out vec2 v_extent;        // view-space half size of the point square at the centre's depth

// A point at view-space centre c covering the square of view half size `half_size` around it.
void emit_sprite(vec3 c, float half_size, mat4 proj, bool ortho) {
    float per_depth = ortho ? 1.0 : 1.0 / max(-c.z, 1e-6);
    vec2 ndc_per_view = vec2(proj[0][0], proj[1][1]) * per_depth;  // NDC per view-space metre
    vec2 half_px = half_size * ndc_per_view * 0.5 * u_target_px;
    float size = min(2.0 * max(half_px.x, half_px.y), u_max_point_px);
    v_center = c;
    v_extent = size / u_target_px / ndc_per_view;  // half size (px) / (px per view metre)
    gl_PointSize = size;
    gl_Position = proj * vec4(c, 1.0);
    gl_Position.xy *= u_guard;
}
