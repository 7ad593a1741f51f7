// What a pixel that misses the mesh sees (prt_cli/render/background.py): the environment map
// looked up at R⁻¹d (lat-long, bilinear, wrapping in azimuth: prt_cli/texture.py), the
// lighting's SH reconstruction Σ l_i Y_i(d) (prt_cli/sh.py's eval_sh, same recurrence), or a
// colour; d is the primary ray of the pixel centre (conventions §6).

uniform int u_kind;          // 0 colour, 1 env, 2 sh
uniform vec3 u_color;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tan;          // (tan(fov/2), tan(fov/2)·H/W)
uniform vec2 u_size;         // canvas pixels
uniform mat3 u_rotation;     // the lighting's rotation R
uniform highp sampler2D u_env;
uniform int u_bands;
uniform vec4 u_light[192];   // rotated lighting, as in surface.vert

out vec4 o_color;

const float PI = 3.14159265358979;

float coeff(int c, int i) { return u_light[c * 64 + i / 4][i % 4]; }

vec3 coeffs(int i) { return vec3(coeff(0, i), coeff(1, i), coeff(2, i)); }

vec3 shBackground(vec3 d) {
  // Y_lm = √2 K P_l^|m| (cos mφ | sin |m|φ): Q[l, m] by the recurrence of sh.py's
  // _polynomial_legendre in z, times Re/Im (x + iy)^m.
  vec3 sum = vec3(0.0);
  float diag = 0.28209479177387814;   // 1/√(4π)
  float cm = 1.0, sm = 0.0;
  for (int m = 0; m < 16; m++) {
    if (m >= u_bands) break;
    if (m > 0) diag *= -sqrt((2.0 * float(m) + 1.0) / (2.0 * float(m)));
    float q2 = 0.0, q1 = 0.0;
    for (int l = m; l < 16; l++) {
      if (l >= u_bands) break;
      float q;
      if (l == m) {
        q = diag;
      } else if (l == m + 1) {
        q = sqrt(2.0 * float(m) + 3.0) * d.z * diag;
      } else {
        float fl = float(l), fm = float(m);
        float a = sqrt((4.0 * fl * fl - 1.0) / (fl * fl - fm * fm));
        float b = sqrt(((fl - 1.0) * (fl - 1.0) - fm * fm) / (4.0 * (fl - 1.0) * (fl - 1.0) - 1.0));
        q = a * (d.z * q1 - b * q2);
      }
      q2 = q1;
      q1 = q;
      int base = l * (l + 1);
      if (m == 0) {
        sum += coeffs(base) * q;
      } else {
        sum += coeffs(base + m) * (1.4142135623730951 * q * cm);
        sum += coeffs(base - m) * (1.4142135623730951 * q * sm);
      }
    }
    float c2 = cm * d.x - sm * d.y;
    sm = cm * d.y + sm * d.x;
    cm = c2;
  }
  return sum;
}

vec3 envTexel(ivec2 p) { return texelFetch(u_env, p, 0).rgb; }

vec3 envBackground(vec3 d) {
  // L'(d) = L(R⁻¹d); R⁻¹ = Rᵀ. Lat-long (conventions §3): φ = atan2(x, −z), θ = acos y.
  vec3 w = transpose(u_rotation) * d;
  ivec2 size = textureSize(u_env, 0);
  float phi = atan(w.x, -w.z);
  if (phi < 0.0) phi += 2.0 * PI;
  float theta = acos(clamp(w.y, -1.0, 1.0));
  float px = phi / (2.0 * PI) * float(size.x) - 0.5;
  float py = clamp(theta / PI * float(size.y) - 0.5, 0.0, float(size.y - 1));
  float x0 = floor(px), y0 = floor(py);
  float fx = px - x0, fy = py - y0;
  int i0 = int(x0);                      // px ∈ [−½, W − ½): x0 ∈ [−1, W − 1]
  if (i0 < 0) i0 += size.x;
  int i1 = i0 + 1 == size.x ? 0 : i0 + 1;
  int j0 = int(y0), j1 = min(j0 + 1, size.y - 1);
  vec3 top = envTexel(ivec2(i0, j0)) * (1.0 - fx) + envTexel(ivec2(i1, j0)) * fx;
  vec3 bot = envTexel(ivec2(i0, j1)) * (1.0 - fx) + envTexel(ivec2(i1, j1)) * fx;
  return top * (1.0 - fy) + bot * fy;
}

void main() {
  vec2 xy = (gl_FragCoord.xy / u_size) * 2.0 - 1.0;   // pixel centres, y up
  vec3 d = normalize(u_forward + xy.x * u_tan.x * u_right + xy.y * u_tan.y * u_up);
  vec3 L = u_kind == 1 ? envBackground(d) : u_kind == 2 ? shBackground(d) : u_color;
  o_color = vec4(prtDisplay(L), 1.0);
}
