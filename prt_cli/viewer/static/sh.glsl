// prt's real SH (conventions §2; prt_cli/sh.py's sh_rows, the same recurrence) of GLOSSY_BANDS
// bands at a unit direction d, each weighted by the lobe's zonal weight ρ_l of its band: the
// vector ρ_l·Y_lm(d) the glossy term dots with the transferred radiance (conventions §8).
// Normalised Legendre functions Q_lm = K_l^m P_l^m / sin^m θ by the three-term recurrence
// (no factorials), the azimuthal part √2 (Re, Im)(x + iy)^m by one complex product per m.
// Four coefficients a vec4: coefficient i in component i mod 4 of y[i / 4].

#define SH_COEFFS (GLOSSY_BANDS * GLOSSY_BANDS)
#define SH_VEC4 ((SH_COEFFS + 3) / 4)

uniform float u_rho[GLOSSY_BANDS];

// The recurrence's constants, written by the page in front of this file (glossy.js's
// shConstants, float64 rounded to float32): SH_DIAG[m] = Q_mm, SH_NEXT[m] = √(2m + 3), and for
// l ≥ m + 2 at [m·GLOSSY_BANDS + l] SH_A = √((4l² − 1)/(l² − m²)),
// SH_B = √(((l − 1)² − m²)/(4(l − 1)² − 1)) — no square root or division per pixel.
// const float SH_DIAG[GLOSSY_BANDS], SH_NEXT[GLOSSY_BANDS], SH_A[…], SH_B[…];

void shLobe(vec3 d, out vec4 y[SH_VEC4]) {
  float c[4 * SH_VEC4];
  for (int i = 0; i < 4 * SH_VEC4; i++) c[i] = 0.0;
  float re = 1.41421356237310, im = 0.0;      // √2 (Re, Im)(x + iy)^m
  for (int m = 0; m < GLOSSY_BANDS; m++) {
    if (m > 0) {
      float r = re * d.x - im * d.y;
      im = re * d.y + im * d.x;
      re = r;
    }
    float q1 = SH_DIAG[m], q0 = SH_NEXT[m] * d.z * q1;
    for (int l = m; l < GLOSSY_BANDS; l++) {
      float q;
      if (l == m) {
        q = q1;
      } else if (l == m + 1) {
        q = q0;
      } else {
        int k = m * GLOSSY_BANDS + l;
        q = SH_A[k] * (d.z * q0 - SH_B[k] * q1);
        q1 = q0;
        q0 = q;
      }
      int at = l * (l + 1);
      float rho = u_rho[l];
      if (m == 0) {
        c[at] = rho * q;
      } else {
        c[at + m] = rho * q * re;
        c[at - m] = rho * q * im;
      }
    }
  }
  for (int k = 0; k < SH_VEC4; k++) y[k] = vec4(c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]);
}
