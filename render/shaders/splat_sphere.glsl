// Ray-sphere: |ro + t rd - c|^2 = r^2, nearest root; chord = length of the ray inside the sphere.
// The discriminant is r^2 - |oc - (oc.rd) rd|^2 (the ray's squared miss distance), not b^2 - c:
// at 1 m from a 2 mm particle b^2 and c agree to 6 digits and float32 would lose the difference
// (Haines et al., "Precision Improvements for Ray/Sphere Intersection", Ray Tracing Gems 2019).
flat in float v_radius;
flat in vec3 v_tint;

bool splat_hit(out Hit h) {
    vec3 ro, rd;
    view_ray(ro, rd);
    vec3 oc = ro - v_center;
    float b = dot(oc, rd);
    vec3 miss = oc - b * rd;
    float disc = v_radius * v_radius - dot(miss, miss);
    if (disc < 0.0) return false;
    float s = sqrt(disc);
    h.pos = ro + (-b - s) * rd;
    h.normal = (h.pos - v_center) / v_radius;
    h.chord = 2.0 * s;
    return true;
}

float splat_radius() { return v_radius; }
