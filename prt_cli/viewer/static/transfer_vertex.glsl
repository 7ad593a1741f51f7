// The transfer lookup of the glossy surface: this fragment's transferred radiance M·l, one
// plane (four numbers of the lit texture) at a time. Per vertex, as prt render computes it
// (prt_cli/render/glossy.py's GlossyFrame.shade): the lit vectors of the hit triangle's three
// corners (their transport rows v_rows) blended with the pixel's barycentrics v_bary (the
// rasteriser's perspective-correct interpolation of the corners' unit vectors: the weights of
// the ray through the pixel centre). This function is the one place that says where a
// fragment's transfer comes from: per texel (TEXEL, a glossy-texel transport, as
// prt_cli/render/texel.py's GlossyTexelFrame) the lit vectors of the four rows the atlas gives
// the fragment (atlas.glsl's taps, found once per fragment), mixed with their bilinear weights.

uniform highp sampler2DArray u_lit;
uniform int u_litSlices;

#if TEXEL
vec4 transferAt(int plane) {
  vec4 g = texelFetch(u_lit, planar(g_taps.x, plane, u_litSlices), 0) * g_tapWeights.x;
  g += texelFetch(u_lit, planar(g_taps.y, plane, u_litSlices), 0) * g_tapWeights.y;
  g += texelFetch(u_lit, planar(g_taps.z, plane, u_litSlices), 0) * g_tapWeights.z;
  g += texelFetch(u_lit, planar(g_taps.w, plane, u_litSlices), 0) * g_tapWeights.w;
  return g;
}
#else
flat in ivec3 v_rows;   // the transport rows of the triangle's corners (surface.vert)
in vec3 v_bary;         // the pixel's barycentrics

vec4 transferAt(int plane) {
  vec4 g = texelFetch(u_lit, planar(v_rows.x, plane, u_litSlices), 0) * v_bary.x;
  g += texelFetch(u_lit, planar(v_rows.y, plane, u_litSlices), 0) * v_bary.y;
  g += texelFetch(u_lit, planar(v_rows.z, plane, u_litSlices), 0) * v_bary.z;
  return g;
}
#endif
