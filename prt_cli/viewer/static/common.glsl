// Shared by every fragment shader: the display transform of prt_cli/imageio.py's
// encode_display — ×2^EV, tone map, sRGB encode — with the same constants, so that a pixel of
// the canvas is the pixel prt render writes to a PNG.

uniform float u_exposure;   // 2^EV (prt: colour * float32(2 ** exposure))
uniform int u_tonemap;      // 0 clamp, 1 reinhard x/(1+x), 2 aces (Narkowicz 2015)

vec3 prtTonemap(vec3 x) {
  // Beyond 1e18 every operator is saturated; capping keeps ACES's x² finite.
  x = clamp(x, 0.0, 1e18);
  if (u_tonemap == 1) {
    x = x / (1.0 + x);
  } else if (u_tonemap == 2) {
    x = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
  }
  return clamp(x, 0.0, 1.0);
}

float prtSrgb(float v) {
  // IEC 61966-2-1, as linear_to_srgb
  v = clamp(v, 0.0, 1.0);
  return v <= 0.0031308 ? v * 12.92 : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

vec3 prtDisplay(vec3 linear) {
  vec3 x = prtTonemap(linear * u_exposure);
  return vec3(prtSrgb(x.r), prtSrgb(x.g), prtSrgb(x.b));
}
