// The view ray through this fragment of a point sprite (sprite_common.glsl): from the eye
// (perspective) or straight down -Z (orthographic).
struct Hit { vec3 pos; vec3 normal; float chord; };
uniform bool u_ortho;
flat in vec3 v_center;  // view space
flat in vec2 v_extent;  // view-space half size of the point square at the centre's depth

void view_ray(out vec3 ro, out vec3 rd) {
    // gl_PointCoord runs from the square's upper left corner, y down
    vec2 q = vec2(2.0 * gl_PointCoord.x - 1.0, 1.0 - 2.0 * gl_PointCoord.y);
    vec3 on_plane = v_center + vec3(q * v_extent, 0.0);
    ro = u_ortho ? vec3(on_plane.xy, 0.0) : vec3(0.0);
    rd = u_ortho ? vec3(0.0, 0.0, -1.0) : normalize(on_plane);
}
