// PRT at run time: the exit radiance of a vertex is albedo · Σ_i l_i T_v,i (conventions §5),
// per colour channel, over the first min(n_light, n_transport)² coefficients — the matrix
// product of prt_cli/render/shading.py's DiffuseShader.vertex_light, one vertex per invocation.
// The transport is a texture array read with texelFetch (prt_cli/viewer/data.py,
// TextureLayout): vertex v's `u_stride` RGBA texels start at texel v·stride, row-major.
//
// Run as points with the rasteriser off, once per drawn vertex, whenever the lighting, its
// rotation or the transport changes; transform feedback keeps the result in a buffer that
// the surface pass (surface.vert) reads as an attribute, so a frame in which only the camera
// moves does no PRT work at all.

uniform highp sampler2DArray u_transport;
uniform int u_stride;        // texels per vertex
uniform int u_perRow;        // vertices per texture row
uniform int u_rowsPerLayer;  // rows of one layer
uniform int u_channelTexels; // texels per colour channel (per-channel transports)
uniform int u_texels;        // texels used: ⌈min(n_light, n_transport)² / 4⌉
uniform bool u_perChannel;
uniform bool u_split;        // drawn vertices carry their transport row in a_vid
uniform bool u_textured;     // albedo per pixel from the texture (the fragment shader)
uniform vec4 u_light[192];   // rotated lighting: R at 0…63, G at 64…127, B at 128…191

in vec3 a_albedo;
in uint a_vid;

out vec3 v_radiance;   // albedo · Σ l T, or Σ l T when the albedo comes from the texture

void main() {
  int vid = u_split ? int(a_vid) : gl_VertexID;
  int row = vid / u_perRow;
  int x0 = (vid - row * u_perRow) * u_stride;
  int layer = row / u_rowsPerLayer;
  ivec3 at = ivec3(x0, row - layer * u_rowsPerLayer, layer);
  vec3 s = vec3(0.0);
  if (u_perChannel) {
    int g = u_channelTexels, b = 2 * u_channelTexels;
    for (int k = 0; k < u_texels; k++) {
      s.r += dot(texelFetch(u_transport, at + ivec3(k, 0, 0), 0), u_light[k]);
      s.g += dot(texelFetch(u_transport, at + ivec3(g + k, 0, 0), 0), u_light[64 + k]);
      s.b += dot(texelFetch(u_transport, at + ivec3(b + k, 0, 0), 0), u_light[128 + k]);
    }
  } else {
    for (int k = 0; k < u_texels; k++) {
      vec4 t = texelFetch(u_transport, at + ivec3(k, 0, 0), 0);
      s += vec3(dot(t, u_light[k]), dot(t, u_light[64 + k]), dot(t, u_light[128 + k]));
    }
  }
  v_radiance = u_textured ? s : s * a_albedo;
  gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
