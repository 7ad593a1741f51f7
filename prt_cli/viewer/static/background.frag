// What a pixel that misses the mesh sees (prt_cli/render/background.py), one program per kind
// (KIND is defined when compiling: a shader that branched between kinds would pay for all of
// them on a CPU rasteriser): 0 a colour; 1 the environment map looked up at R⁻¹d (lat-long,
// conventions §3); 2 the lighting's SH reconstruction Σ l_i Y_i(d) (the map without its
// split-off lights) plus each light's disc, a uniform cap (conventions §7). d is the primary
// ray of the pixel centre (conventions §6).
//
// The SH reconstruction is tabulated as a lat-long with a row at each pole (shgrid.js) whenever
// the lighting or its rotation changes, and read bilinearly here: exact at the texel centres,
// second-order accurate between them, poles included.

uniform vec3 u_color;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tan;          // (tan(fov/2), tan(fov/2)·H/W)
uniform vec2 u_size;         // canvas pixels
uniform mat3 u_rotation;     // the lighting's rotation R
uniform highp sampler2D u_map;   // env: the lat-long map; sh: the SH grid (RGB32F texels)
uniform int u_nDiscs;            // sh: the lights, rotated: direction, radiance, cos(half angle)
uniform vec3 u_discDir[8];
uniform vec3 u_discRadiance[8];
uniform float u_discCos[8];

out vec4 o_color;

const float PI = 3.14159265358979;

// Bilinear lookup at pixel coordinates (px, py) (centre of texel i at i), repeating in x and
// clamped in y — prt_cli/texture.py's bilinear with wrap_x.
vec3 bilinear(float px, float py) {
  ivec2 size = textureSize(u_map, 0);
  py = clamp(py, 0.0, float(size.y - 1));
  float x0 = floor(px), y0 = floor(py);
  float fx = px - x0, fy = py - y0;
  int i0 = int(x0) % size.x;
  if (i0 < 0) i0 += size.x;
  int i1 = i0 + 1 == size.x ? 0 : i0 + 1;
  int j0 = int(y0), j1 = min(j0 + 1, size.y - 1);
  vec3 top = texelFetch(u_map, ivec2(i0, j0), 0).rgb * (1.0 - fx)
           + texelFetch(u_map, ivec2(i1, j0), 0).rgb * fx;
  vec3 bot = texelFetch(u_map, ivec2(i0, j1), 0).rgb * (1.0 - fx)
           + texelFetch(u_map, ivec2(i1, j1), 0).rgb * fx;
  return top * (1.0 - fy) + bot * fy;
}

void main() {
  vec2 xy = (gl_FragCoord.xy / u_size) * 2.0 - 1.0;   // pixel centres, y up
  vec3 d = normalize(u_forward + xy.x * u_tan.x * u_right + xy.y * u_tan.y * u_up);
  vec2 size = vec2(textureSize(u_map, 0));
#if KIND == 1
  // L'(d) = L(R⁻¹d), R⁻¹ = Rᵀ; lat-long: φ = atan2(x, −z) in [0, 2π), θ = acos y
  vec3 w = transpose(u_rotation) * d;
  float phi = atan(w.x, -w.z);
  if (phi < 0.0) phi += 2.0 * PI;
  vec3 L = bilinear(phi / (2.0 * PI) * size.x - 0.5, acos(clamp(w.y, -1.0, 1.0)) / PI * size.y - 0.5);
#elif KIND == 2
  // the grid holds the rotated lighting: look up d itself; rows 0 and H + 1 are the poles
  float phi = atan(d.x, -d.z);
  if (phi < 0.0) phi += 2.0 * PI;
  float theta = acos(clamp(d.y, -1.0, 1.0));
  float h = size.y - 2.0, t1 = 0.5 * PI / h;
  float py = theta < t1 ? theta / t1
           : theta > PI - t1 ? h + 1.0 - (PI - theta) / t1
           : theta / PI * h + 0.5;
  vec3 L = bilinear(phi / (2.0 * PI) * size.x - 0.5, py);
  for (int k = 0; k < 8; k++) {
    if (k >= u_nDiscs) break;
    if (dot(d, u_discDir[k]) >= u_discCos[k]) L += u_discRadiance[k];
  }
#else
  vec3 L = u_color;
#endif
  o_color = vec4(prtDisplay(L), 1.0);
}
