// PRT at run time: the exit radiance of a vertex is albedo · Σ_i l_i T_v,i (conventions §5),
// per colour channel, over the first min(n_light, n_transport)² coefficients — the matrix
// product of prt_cli/render/shading.py's DiffuseShader.vertex_light, one vertex per invocation.
// The transport is a texture array read with texelFetch (prt_cli/viewer/data.py,
// TextureLayout): vertex v's `u_stride` RGBA texels start at texel v·stride, row-major.
//
// With lights split off the map, the lights' own SH l_L reaches the vertex through the indirect
// part only, as prt render computes it (u_extraMode): 1, a transport that keeps its direct
// part T⁰: Σ_i (l_i + l_L,i) T_v,i − Σ_i l_L,i T⁰_v,i (u_light holds l + l_L, u_lightsSH l_L;
// T⁰ is mono, the same for every channel); 2, one that keeps the indirect part itself at more
// bands, I (`lights_indirect`, mono or per channel like T): Σ_i l_i T_v,i + Σ_{i<L} l_L,i I_v,i
// (u_light holds l alone, u_lightsSH l_L over I's L coefficients). Their direct light is the
// surface pass's.
//
// The same pass computes the rows of a per-texel transport (one point per row, u_split off,
// no albedo: the surface pass reads the rows through the atlas) and the back of a two-sided
// bake (its own transport and parts, into its own buffer).
//
// Run as points with the rasteriser off, once per drawn vertex, whenever the lighting, its
// rotation or the transport changes; transform feedback keeps the result in a buffer that
// the surface pass (surface.vert) reads as an attribute, so a frame in which only the camera
// moves does no PRT work at all.

uniform highp sampler2DArray u_transport;
uniform highp sampler2DArray u_extra;    // T⁰ (u_extraMode 1) or I (u_extraMode 2)
uniform int u_stride;        // texels per vertex
uniform int u_perRow;        // vertices per texture row
uniform int u_rowsPerLayer;  // rows of one layer
uniform int u_channelTexels; // texels per colour channel (per-channel transports)
uniform int u_texels;        // texels used: ⌈min(n_light, n_transport)² / 4⌉
uniform int u_extraStride;   // the same three for the extra part's own layout
uniform int u_extraPerRow;
uniform int u_extraRowsPerLayer;
uniform int u_extraChannelTexels;  // its texels per channel (I per channel)
uniform int u_extraTexels;   // its texels used: ⌈n²/4⌉ (T⁰) or ⌈L/4⌉ (I)
uniform bool u_perChannel;
uniform bool u_extraPerChannel;
uniform int u_extraMode;     // 0 none, 1 subtract Σ l_L T⁰, 2 add Σ l_L I
uniform bool u_split;        // drawn vertices carry their transport row in a_vid
uniform bool u_textured;     // albedo per pixel from the texture (the fragment shader)

// The rotated lighting in two uniform blocks, sized by the page for the most coefficients a
// transport of the scene uses (CHANNEL_VEC4 = ⌈n²/4⌉ vec4 per channel): channel c's coefficient
// i at vec4 c·CHANNEL_VEC4 + ⌊i/4⌋, component i mod 4. At 32 bands (1,024 coefficients) one
// block is 3 × 256 vec4 = 12 KB — within the 16 KB every WebGL2 implementation gives a block,
// where the 256 vec4 of plain vertex uniforms it guarantees would hold 5 bands.
layout(std140) uniform Lighting {
  vec4 u_light[3 * CHANNEL_VEC4];     // l, or l + l_L with u_extraMode 1
};
layout(std140) uniform LightsSH {
  vec4 u_lightsSH[3 * CHANNEL_VEC4];  // l_L (read with u_extraMode 1 or 2 only)
};

in vec3 a_albedo;
in uint a_vid;

// albedo · Σ l T, or Σ l T when the albedo comes from the texture (alpha 1: RGBA texels, so
// that the glossy surface copies the buffer into a texture without a conversion)
out vec4 v_radiance;

ivec3 texelOf(int vid, int stride, int perRow, int rowsPerLayer) {
  int row = vid / perRow;
  int layer = row / rowsPerLayer;
  return ivec3((vid - row * perRow) * stride, row - layer * rowsPerLayer, layer);
}

void main() {
  int vid = u_split ? int(a_vid) : gl_VertexID;
  ivec3 at = texelOf(vid, u_stride, u_perRow, u_rowsPerLayer);
  vec3 s = vec3(0.0);
  if (u_perChannel) {
    int g = u_channelTexels, b = 2 * u_channelTexels;
    for (int k = 0; k < u_texels; k++) {
      s.r += dot(texelFetch(u_transport, at + ivec3(k, 0, 0), 0), u_light[k]);
      s.g += dot(texelFetch(u_transport, at + ivec3(g + k, 0, 0), 0), u_light[CHANNEL_VEC4 + k]);
      s.b += dot(texelFetch(u_transport, at + ivec3(b + k, 0, 0), 0), u_light[2 * CHANNEL_VEC4 + k]);
    }
  } else {
    for (int k = 0; k < u_texels; k++) {
      vec4 t = texelFetch(u_transport, at + ivec3(k, 0, 0), 0);
      s += vec3(dot(t, u_light[k]), dot(t, u_light[CHANNEL_VEC4 + k]),
                dot(t, u_light[2 * CHANNEL_VEC4 + k]));
    }
  }
  if (u_extraMode != 0) {
    ivec3 d = texelOf(vid, u_extraStride, u_extraPerRow, u_extraRowsPerLayer);
    vec3 e = vec3(0.0);
    if (u_extraPerChannel) {
      int g = u_extraChannelTexels, b = 2 * u_extraChannelTexels;
      for (int k = 0; k < u_extraTexels; k++) {
        e.r += dot(texelFetch(u_extra, d + ivec3(k, 0, 0), 0), u_lightsSH[k]);
        e.g += dot(texelFetch(u_extra, d + ivec3(g + k, 0, 0), 0), u_lightsSH[CHANNEL_VEC4 + k]);
        e.b += dot(texelFetch(u_extra, d + ivec3(b + k, 0, 0), 0), u_lightsSH[2 * CHANNEL_VEC4 + k]);
      }
    } else {
      for (int k = 0; k < u_extraTexels; k++) {
        vec4 t = texelFetch(u_extra, d + ivec3(k, 0, 0), 0);
        e += vec3(dot(t, u_lightsSH[k]), dot(t, u_lightsSH[CHANNEL_VEC4 + k]),
                  dot(t, u_lightsSH[2 * CHANNEL_VEC4 + k]));
      }
    }
    s += u_extraMode == 1 ? -e : e;
  }
  v_radiance = vec4(u_textured ? s : s * a_albedo, 1.0);
  gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
