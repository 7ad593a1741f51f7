// Gouraud-interpolated PRT radiance (times the texture's albedo per pixel where the mesh has
// one, prt_cli/texture.py's sample_uv: bilinear, repeat, v up), plus the direct light of the
// lights split off the map (conventions §7), each albedo/π · L · ∫_cap V max(0, n·ω) dω with
// the visibility V from a shadow map filtered over the light's angular size (V = 1 with an
// unshadowed transport, as prt render), then prt's display transform. (The lights' bounce
// light is in the radiance pass's Σ l·T.)
//
// Fronts and backs (conventions §12): the fragment is on its triangle's front when the
// triangle's winding on screen (gl_FrontFacing) is the way its winding relates to its front
// (v_agree) — the flat normal turned to the vertex normals' side decides, as in prt render,
// not the interpolated normal. A back is opaque black (no SH part, no lights), unless the bake
// is two-sided (TWO_SIDED): then it shows its own transport's radiance, and the lights' direct
// light with the normal turned over (the same shadow map: it holds depths, not sides). A
// glossy transport has no back: its backs are black.
//
// GLOSSY adds the glossy term of conventions §8 as prt render's GlossyShader computes it: with
// n the interpolated shading normal, v the unit vector towards the camera and
// r = 2(n·v)n − v, ks · Σ_i ρ_l(i) Y_i(r) (M·l)_i — the transferred radiance M·l of the
// pixel from transferAt (transfer_vertex.glsl: the corners' vectors interpolated) — and for
// each split-off light its highlight ks (s+1)/2π · L · V · ∫_cap H max(0, r·ω)^s dω, the same
// visibility V as its diffuse light and the cap's integral by a fixed quadrature (lobeOverCap).

uniform sampler2D u_albedoTex;

#define MAX_LIGHTS 8
uniform int u_nLights;
uniform vec3 u_lightDir[MAX_LIGHTS];       // unit, towards the light, rotated with the lighting
uniform vec3 u_lightRadiance[MAX_LIGHTS];  // L, mean radiance over the cap
uniform float u_lightSin2[MAX_LIGHTS];     // sin² α of the cap's half-angle α
uniform float u_lightTan[MAX_LIGHTS];      // tan α
uniform mat4 u_lightMatrix[MAX_LIGHTS];    // world → shadow map (u, v, depth) in [0, 1]³
uniform highp sampler2DArrayShadow u_shadow;
uniform highp sampler2DArray u_shadowDepth;
uniform float u_shadowSpan;    // world size of the shadow map's side (and of its depth range)
uniform float u_shadowTexels;  // its resolution
uniform bool u_shadowed;       // false for an unshadowed bake: its lights cast no shadow either

#define PULLED (GLOSSY || TEXEL)
#define ALBEDO ((LIGHTS || PULLED) && !TEXTURED)

flat in float v_agree;
#if !TEXEL
in vec3 v_radiance;
#endif
#if TWO_SIDED && !TEXEL
in vec3 v_backRadiance;
#endif
#if TEXTURED
in vec2 v_uv;
#endif
#if LIGHTS || GLOSSY
in vec3 v_normal;
in vec3 v_world;
#endif
#if ALBEDO
in vec3 v_albedo;
#endif
#if TEXEL
// atlas.glsl (atlasTaps, atlasLight) is compiled in front of this file: the rows' radiance
// Σ l·T of the front (and of a two-sided bake's back), per row, from the radiance pass
uniform highp sampler2DArray u_rowLight;
uniform highp sampler2DArray u_backRowLight;
uniform int u_rowSlices;
#endif
#if GLOSSY
uniform vec3 u_eye;        // the camera's origin
uniform vec3 u_specular;   // ks
uniform float u_exponent;  // s
#endif

out vec4 o_color;

const float PI = 3.14159265358979;

#if LIGHTS
// ∫_cap max(0, n·ω) dω of a uniform cap of half-angle α at angle θ from the normal, exact
// including the part of the cap below the horizon (Snyder 1996; the form of Lagarde & de
// Rousiers, "Moving Frostbite to PBR", 2014, eq. 26): π sin²α cos θ when the cap is above.
float capCosine(float cosTheta, float sin2) {
  if (cosTheta * cosTheta > sin2) return PI * sin2 * max(cosTheta, 0.0);
  float sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 0.0));
  float x = sqrt(max(1.0 / sin2 - 1.0, 0.0));
  float y = clamp(-x * cosTheta / max(sinTheta, 1e-7), -1.0, 1.0);
  float sy = sinTheta * sqrt(max(1.0 - y * y, 0.0));
  return max((cosTheta * acos(y) - x * sy) * sin2 + atan(sy, x), 0.0);
}

// The filter's taps, points of a Fibonacci spiral in the unit disc (constants the page
// writes in front of this file, so no tap costs a sine): PCF_DISC area-uniform (PCF over the
// cone's disc); SEARCH_DISC uniform in radius, with SEARCH_RADIUS = |point| (the blocker
// search: denser near the receiver, where the cone of a close blocker is narrow).
// #define SEARCH_TAPS, PCF_TAPS; const vec2 SEARCH_DISC[], PCF_DISC[]; const float SEARCH_RADIUS[]

// Visibility of light k from a point: percentage-closer soft shadows (Fernando 2005) sized by
// the cap. A receiver at depth z sees the cap through a cone of half-angle α; an occluder at
// depth z_b cuts the cone in a disc of radius (z − z_b)·tan α, and the fraction of that disc it
// covers is the fraction of the cap it hides. The blocker search looks over the widest such
// disc and keeps the texels that lie inside the cone at their own depth (a blocker beside the
// cone does not widen the penumbra; the receiver's own texel always counts, for contact
// shadows); PCF — a hardware 2×2 compare per tap — then filters over the disc of the mean
// blocker depth. Every tap compares against the receiver's own plane at that tap (receiver
// plane depth bias: Isidoro 2006), so a wide kernel on a surface sloping away from the light
// does not shadow the surface with itself.
float visibility(int k, vec3 ng) {
  float texel = u_shadowSpan / u_shadowTexels;
  // Against acne, a texel and a half towards the light — not along the normal: a normal
  // offset also moves the lookup sideways in the map (by 1.5 texels · sin θ), which shifts
  // every shadow edge on the receiver, by ~2.6 texels on the ground under a 30° sun; measured
  // against prt render's rays, the penumbra band's mean error fell from 2.0–2.3 to 1.1–2.3
  // levels (tests/test_viewer_lights.py) and on the README scene from 6.8 to 2.5.
  vec3 p = v_world + u_lightDir[k] * (1.5 * texel);
  vec3 s = (u_lightMatrix[k] * vec4(p, 1.0)).xyz;
  if (any(lessThan(s, vec3(0.0))) || any(greaterThan(s, vec3(1.0)))) return 1.0;
  // depth of the receiver's plane per unit of (u, v) offset, from its geometric normal in the
  // light's frame (the matrix rows are right, up and −d, all scaled by 1/span)
  vec3 ln = mat3(u_lightMatrix[k]) * ng;
  vec2 grad = -ln.xy / (abs(ln.z) > 1e-3 ? ln.z : 1e-3);
  float g = length(grad);
  if (g > 8.0) grad *= 8.0 / g;
  float zr = s.z - 1.5 / u_shadowTexels;                 // a texel and a half of depth bias
  float tanA = u_lightTan[k];
  float search = max(tanA * zr, 1.0 / u_shadowTexels);
  float z0 = texture(u_shadowDepth, vec3(s.xy, float(k))).r;
  float nearest = z0 < zr ? z0 : -1.0;
  for (int i = 0; i < SEARCH_TAPS; i++) {
    vec2 o = SEARCH_DISC[i] * search;
    float zo = zr + dot(grad, o);
    float zb = texture(u_shadowDepth, vec3(s.xy + o, float(k))).r;
    if (zb < zo && SEARCH_RADIUS[i] * search <= max(tanA * (zo - zb), 1.0 / u_shadowTexels)) {
      nearest = max(nearest, zr - (zo - zb));
    }
  }
  if (nearest < 0.0) return 1.0;
  float radius = max(tanA * (zr - nearest), 0.5 / u_shadowTexels);
  float lit = 0.0;
  for (int i = 0; i < PCF_TAPS; i++) {
    vec2 o = PCF_DISC[i] * radius;
    lit += texture(u_shadow, vec4(s.xy + o, float(k), zr + dot(grad, o)));
  }
  return lit / float(PCF_TAPS);
}

#endif

#if GLOSSY
// transfer_vertex.glsl (transferAt) and sh.glsl (shLobe) are compiled in front of this file.

// ks · Σ_i ρ_l Y_i(r) (M·l)_i, per channel (the lit planes: R's, then G's, then B's).
vec3 glossySH(vec3 r) {
  vec4 y[SH_VEC4];
  shLobe(r, y);
  vec3 g = vec3(0.0);
  for (int k = 0; k < SH_VEC4; k++) {
    g.r += dot(transferAt(k), y[k]);
    g.g += dot(transferAt(SH_VEC4 + k), y[k]);
    g.b += dot(transferAt(2 * SH_VEC4 + k), y[k]);
  }
  return u_specular * g;
}

#if LIGHTS
// ∫_cap H(ω) max(0, r·ω)^s dω over light k's cap, H = [n·ω > 0]: the mean over the PCF
// spiral's points mapped to the cap (area-uniform in the disc is uniform in solid angle on the
// cap: cos θ = 1 − ρ²(1 − cos α)), times the cap's solid angle. prt render estimates the same
// integral from its shadow rays' random points of the cap; the lobe is smooth across a cap
// (a 0.27° sun, a few-degree softbox), so both agree to far below a display level.
float lobeOverCap(int k, vec3 n, vec3 r) {
  vec3 d = u_lightDir[k];
  vec3 t = normalize(cross(abs(d.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0), d));
  vec3 b = cross(d, t);
  float oneMinusCos = u_lightSin2[k] / (1.0 + sqrt(max(1.0 - u_lightSin2[k], 0.0)));
  float sum = 0.0;
  for (int i = 0; i < PCF_TAPS; i++) {
    vec2 p = PCF_DISC[i];
    float rr = dot(p, p);
    float ct = 1.0 - rr * oneMinusCos;
    float st = sqrt(max(1.0 - ct * ct, 0.0));
    vec3 w = ct * d + (rr > 0.0 ? st * inversesqrt(rr) : 0.0) * (p.x * t + p.y * b);
    if (dot(n, w) > 0.0) sum += pow(max(dot(r, w), 0.0), u_exponent);
  }
  // Ω = 2π(1 − cos α)
  return 2.0 * PI * oneMinusCos * sum / float(PCF_TAPS);
}
#endif
#endif

void main() {
  bool front = gl_FrontFacing == (v_agree > 0.5);
#if !TWO_SIDED
  if (!front) {
    o_color = vec4(0.0, 0.0, 0.0, 1.0);     // one-sided: a back radiates nothing
    return;
  }
#endif
#if TEXEL
  // per texel: the rows' radiance read through the atlas at this fragment, times the albedo
  atlasTaps(v_atlas);
#if TWO_SIDED
  vec3 radiance = front ? atlasLight(u_rowLight, u_rowSlices) : atlasLight(u_backRowLight, u_rowSlices);
#else
  vec3 radiance = atlasLight(u_rowLight, u_rowSlices);
#endif
#elif TWO_SIDED
  vec3 radiance = front ? v_radiance : v_backRadiance;
#else
  vec3 radiance = v_radiance;
#endif
#if TEXTURED
  vec3 albedo = texture(u_albedoTex, vec2(v_uv.x, 1.0 - v_uv.y)).rgb;
  vec3 L = radiance * albedo;
#elif TEXEL
  vec3 albedo = v_albedo;
  vec3 L = radiance * albedo;
#else
  vec3 L = radiance;
#if LIGHTS
  vec3 albedo = v_albedo;
#endif
#endif
#if LIGHTS || GLOSSY
  vec3 n = normalize(v_normal);
  if (!front) n = -n;
#endif
#if GLOSSY
  vec3 toEye = normalize(u_eye - v_world);
  vec3 r = 2.0 * dot(n, toEye) * n - toEye;
  L += glossySH(r);
#endif
#if LIGHTS
  vec3 ng = normalize(cross(dFdx(v_world), dFdy(v_world)));   // the triangle's own plane
  for (int k = 0; k < MAX_LIGHTS; k++) {
    if (k >= u_nLights) break;
    float c = capCosine(dot(n, u_lightDir[k]), u_lightSin2[k]);
    if (c > 0.0) {
      float v = u_shadowed ? visibility(k, ng) : 1.0;
      L += albedo * (u_lightRadiance[k] * (c / PI) * v);
#if GLOSSY
      L += u_specular * u_lightRadiance[k] * ((u_exponent + 1.0) / (2.0 * PI) * v
                                              * lobeOverCap(k, n, r));
#endif
    }
  }
#endif
  o_color = vec4(prtDisplay(L), 1.0);
}
