// The per-texel lookup (conventions §11), as prt render reads a per-texel transport
// (prt_cli/atlas/texels.py's bilinear_taps, prt_cli/render/texel.py): the fragment's atlas UV —
// its triangle's corners' atlas UVs interpolated by the rasteriser, v up — in texel coordinates
// x = u·N, y = (1 − v)·N (row 0 of the atlas at v = 1); the four texels around (x − ½, y − ½),
// clamped to the atlas; each reads the row the texel → row map gives it (−1: nothing, weight 0)
// and the weights are bilinear, renormalised over the taps that read a row. Inside every
// triangle all four taps read a row (the rasteriser is conservative and the gutter is 4 texels
// wide: tests/test_viewer_texels.py checks it), so the renormalisation is prt's own rule kept
// for exactness, not a repair. The taps are found once per fragment (atlasTaps) and then read
// the rows' radiance (atlasLight) or, for a glossy-texel transport, the rows' lit vectors
// (transfer_vertex.glsl's transferAt).

uniform highp isampler2D u_atlasRows;   // N × N int: the row each texel reads, −1 for none
uniform int u_atlasSize;                // N

in vec2 v_atlas;                        // the fragment's atlas UV (surface.vert)

ivec4 g_taps;          // the four taps' rows (0 where a tap reads nothing: its weight is 0)
vec4 g_tapWeights;     // their weights, Σ = 1 (0 where nothing is read)

void atlasTaps(vec2 uv) {
  float n = float(u_atlasSize);
  vec2 xy = vec2(uv.x * n, (1.0 - uv.y) * n) - 0.5;
  vec2 c = floor(xy);
  vec2 f = xy - c;
  ivec2 lo = clamp(ivec2(c), ivec2(0), ivec2(u_atlasSize - 1));
  ivec2 hi = clamp(ivec2(c) + 1, ivec2(0), ivec2(u_atlasSize - 1));
  ivec4 rows = ivec4(texelFetch(u_atlasRows, ivec2(lo.x, lo.y), 0).r,
                     texelFetch(u_atlasRows, ivec2(hi.x, lo.y), 0).r,
                     texelFetch(u_atlasRows, ivec2(lo.x, hi.y), 0).r,
                     texelFetch(u_atlasRows, ivec2(hi.x, hi.y), 0).r);
  vec4 w = vec4((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
  w = mix(vec4(0.0), w, vec4(greaterThanEqual(rows, ivec4(0))));
  float total = w.x + w.y + w.z + w.w;
  g_tapWeights = total > 0.0 ? w / total : vec4(0.0);
  g_taps = max(rows, ivec4(0));
}

// Σ_k w_k · (row k's value) of a one-plane planar texture of per-row values (the radiance
// pass's rows, planar.glsl), in prt render's order.
vec3 atlasLight(highp sampler2DArray rowsTex, int slices) {
  vec3 s = texelFetch(rowsTex, planar(g_taps.x, 0, slices), 0).rgb * g_tapWeights.x;
  s += texelFetch(rowsTex, planar(g_taps.y, 0, slices), 0).rgb * g_tapWeights.y;
  s += texelFetch(rowsTex, planar(g_taps.z, 0, slices), 0).rgb * g_tapWeights.z;
  s += texelFetch(rowsTex, planar(g_taps.w, 0, slices), 0).rgb * g_tapWeights.w;
  return s;
}
