// Fresnel (Schlick 1994) and the dipole diffusion profile R_d(r) (Jensen et al. 2001, eq. 4).
float fresnel_f0(float ior) { float q = (ior - 1.0) / (ior + 1.0); return q * q; }

float fresnel_schlick(float cos_theta, float f0) {
    return f0 + (1.0 - f0) * pow(1.0 - clamp(cos_theta, 0.0, 1.0), 5.0);
}

// Diffuse Fresnel reflectance F_dr (Jensen et al. 2001 after Egan & Hilgeman).
float fresnel_diffuse(float ior) { return -1.440 / (ior * ior) + 0.710 / ior + 0.668 + 0.0636 * ior; }

// R_d(r) per colour channel: real source at depth z_r = 1/sigma_t', virtual source at
// z_v = z_r (1 + 4A/3), A = (1 + F_dr)/(1 - F_dr); sigma_tr = sqrt(3 sigma_a sigma_t').
// The terms that do not depend on r are set up once (dipole_setup), outside the gathering loop.
struct Dipole {
    vec3 sigma_tr;
    vec3 zr;
    vec3 zv;
    vec3 scale;  // alpha' / (4 pi)
};

Dipole dipole_setup(vec3 sigma_a, vec3 sigma_s_prime, float ior) {
    vec3 sigma_t = sigma_a + sigma_s_prime;
    float fdr = fresnel_diffuse(ior);
    float A = (1.0 + fdr) / (1.0 - fdr);
    Dipole d;
    d.sigma_tr = sqrt(3.0 * sigma_a * sigma_t);
    d.zr = 1.0 / sigma_t;
    d.zv = d.zr * (1.0 + 4.0 / 3.0 * A);
    d.scale = sigma_s_prime / sigma_t / (4.0 * 3.14159265);
    return d;
}

vec3 dipole_rd(float r, Dipole d) {
    vec3 dr = sqrt(r * r + d.zr * d.zr);
    vec3 dv = sqrt(r * r + d.zv * d.zv);
    vec3 real_src = d.zr * (d.sigma_tr * dr + 1.0) * exp(-d.sigma_tr * dr) / (dr * dr * dr);
    vec3 virt_src = d.zv * (d.sigma_tr * dv + 1.0) * exp(-d.sigma_tr * dv) / (dv * dv * dv);
    return d.scale * (real_src + virt_src);
}
