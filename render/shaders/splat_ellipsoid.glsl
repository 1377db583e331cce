// Ray-ellipsoid in unit-sphere space: o = M^-1 (ro - c), d = M^-1 rd, |o + s d/|d|| = 1, t = s/|d|.
// The normal is M^-T times the unit-sphere point; chord = 2 sqrt(disc) / |d| as |rd| = 1.
// As for spheres, disc = 1 - |miss|^2 keeps float32 precision (flat ellipsoids make o large).
flat in mat3 v_inv;
flat in float v_radius;
flat in vec3 v_tint;

bool splat_hit(out Hit h) {
    vec3 ro, rd;
    view_ray(ro, rd);
    vec3 o = v_inv * (ro - v_center);
    vec3 d = v_inv * rd;
    float len = length(d);
    vec3 dn = d / len;
    float b = dot(o, dn);
    vec3 miss = o - b * dn;
    float disc = 1.0 - dot(miss, miss);
    if (disc < 0.0) return false;
    float s = sqrt(disc);
    float t = (-b - s) / len;
    h.pos = ro + t * rd;
    h.normal = normalize(transpose(v_inv) * (o + t * d));
    h.chord = 2.0 * s / len;
    return true;
}

float splat_radius() { return v_radius; }
