// The glossy transfer passes (prt_cli/viewer/glossy.py): every row's transferred radiance
// M·l, written four planes of the lit texture at a time (four colour attachments: one layer
// each), one fragment per row of the planar layout.
//
// MODE 0, transfer: M_p·l = Σ_w v_p,w A_w — the row's W numbers v (a vertex's visibility at
// 2n − 1 bands, or a CPCA mean or basis vector) times the table A_w = G_w·l the page computes
// from the Gaunt coefficients and the rotated lighting once per lighting change
// (prt_cli/transport/glossy.py's lighting_table; prt render's RawTransfer.transferred). The
// table block of this draw holds, for each of the four planes it writes, the 4·PLANES rows
// A_w restricted to that plane's four numbers (zero beyond W and beyond the lit planes).
//
// MODE 1, CPCA: M_p·l = (m_k·l) + Σ_n w_pn (b_kn·l) (Sloan, Hall, Hart & Snyder 2003, §4;
// prt render's CpcaTransfer.transferred), from the vertex's cluster k and N weights and the
// lit vectors of its cluster's mean and basis (MODE 0 run over the K·(N + 1) cluster rows).
//
// #define MODE, and PLANES (⌈W/4⌉, MODE 0) or COMPONENTS N and WEIGHT_PLANES ⌈(N+1)/4⌉ (MODE 1).

uniform int u_count;      // rows
uniform int u_slice;      // which slice of 2048² rows this draw covers
#if MODE == 0
uniform highp sampler2DArray u_rows;
uniform int u_rowSlices;
layout(std140) uniform Table {
  vec4 u_table[16 * PLANES];   // plane j of this draw, number w: u_table[j·4·PLANES + w]
};
#else
uniform highp sampler2DArray u_weights;     // (cluster, w_0, w_1, …) per vertex
uniform highp sampler2DArray u_clusterLit;  // the cluster rows' M·l (MODE 0's output)
uniform int u_weightSlices;
uniform int u_clusterSlices;
uniform int u_group;       // this draw writes lit planes 4·u_group … 4·u_group + 3
uniform int u_litPlanes;
#endif

layout(location = 0) out vec4 o_lit0;
layout(location = 1) out vec4 o_lit1;
layout(location = 2) out vec4 o_lit2;
layout(location = 3) out vec4 o_lit3;

void main() {
  int i = min(u_slice * 4194304 + int(gl_FragCoord.y) * 2048 + int(gl_FragCoord.x), u_count - 1);
#if MODE == 0
  vec4 a0 = vec4(0.0), a1 = vec4(0.0), a2 = vec4(0.0), a3 = vec4(0.0);
  for (int p = 0; p < PLANES; p++) {
    vec4 v = texelFetch(u_rows, planar(i, p, u_rowSlices), 0);
    int w = 4 * p;
    a0 += v.x * u_table[w] + v.y * u_table[w + 1] + v.z * u_table[w + 2] + v.w * u_table[w + 3];
    w += 4 * PLANES;
    a1 += v.x * u_table[w] + v.y * u_table[w + 1] + v.z * u_table[w + 2] + v.w * u_table[w + 3];
    w += 4 * PLANES;
    a2 += v.x * u_table[w] + v.y * u_table[w + 1] + v.z * u_table[w + 2] + v.w * u_table[w + 3];
    w += 4 * PLANES;
    a3 += v.x * u_table[w] + v.y * u_table[w + 1] + v.z * u_table[w + 2] + v.w * u_table[w + 3];
  }
  o_lit0 = a0; o_lit1 = a1; o_lit2 = a2; o_lit3 = a3;
#else
  float w[4 * WEIGHT_PLANES];
  for (int p = 0; p < WEIGHT_PLANES; p++) {
    vec4 t = texelFetch(u_weights, planar(i, p, u_weightSlices), 0);
    w[4 * p] = t.x; w[4 * p + 1] = t.y; w[4 * p + 2] = t.z; w[4 * p + 3] = t.w;
  }
  int base = int(w[0]) * (COMPONENTS + 1);
  vec4 acc[4];
  for (int j = 0; j < 4; j++) {
    int plane = min(4 * u_group + j, u_litPlanes - 1);
    vec4 a = texelFetch(u_clusterLit, planar(base, plane, u_clusterSlices), 0);
    vec4 s = vec4(0.0);
    for (int n = 0; n < COMPONENTS; n++) {
      s += w[1 + n] * texelFetch(u_clusterLit, planar(base + 1 + n, plane, u_clusterSlices), 0);
    }
    acc[j] = a + s;
  }
  o_lit0 = acc[0]; o_lit1 = acc[1]; o_lit2 = acc[2]; o_lit3 = acc[3];
#endif
}
