// Glossy PRT in the page (prt_cli/viewer/glossy.py says what the data hold): per lighting
// change the transferred radiance M_p·l of every vertex into the lit texture — on the CPU the
// table A_w = G_w·l (Gaunt coefficients times the rotated lighting), on the GPU the transfer
// pass (transfer.frag) over the vertices' visibilities, or for a CPCA file over the clusters'
// means and bases and then the per-vertex combination — and, once per scene, the textures the
// glossy surface variant pulls its corners from (surface.vert: faces and points).
//
// Texture units: 7 and 8 the pulled geometry's faces and points (geometry.js), 9 the lit
// texture shown; 10–12 the transfer passes' inputs (rows, CPCA weights, the clusters' lit
// vectors). The transfer table reaches the pass in a uniform
// buffer (binding 1), one block per group of four lit planes.

import { HEADER, PLANAR_WIDTH, ViewerError, bytesOf, planarLayout, planarTexture, program,
         sliceHeight } from "./glutil.js";

/** GLSL constants of sh.glsl's recurrence for `n` bands (sh.py's _normalised_legendre). */
export function shConstants(n) {
  const diag = [], next = [], a = new Array(n * n).fill(0), b = new Array(n * n).fill(0);
  let q = 1 / Math.sqrt(4 * Math.PI);
  for (let m = 0; m < n; m++) {
    if (m > 0) q *= -Math.sqrt((2 * m + 1) / (2 * m));
    diag.push(q);
    next.push(Math.sqrt(2 * m + 3));
    for (let l = m + 2; l < n; l++) {
      a[m * n + l] = Math.sqrt((4 * l * l - 1) / (l * l - m * m));
      b[m * n + l] = Math.sqrt(((l - 1) ** 2 - m * m) / (4 * (l - 1) ** 2 - 1));
    }
  }
  const arr = (name, xs) => `const float ${name}[${xs.length}] = float[${xs.length}](` +
    xs.map((x) => x.toPrecision(17)).join(", ") + ");\n";
  return arr("SH_DIAG", diag) + arr("SH_NEXT", next) + arr("SH_A", a) + arr("SH_B", b);
}

/** A lobe is held well when at most this fraction of its energy lies beyond the bands
 *  (prt_cli/render/glossy.py's WELL_REPRESENTED). */
export const WELL_REPRESENTED = 0.05;
/** The most exponent prt accepts (MAX_EXPONENT). */
export const MAX_EXPONENT = 1e4;
const UNIT = { lit: 9, rows: 10, weights: 11, clusterLit: 12 };

/** ρ_l = (s+1) ∫₀¹ t^s P_l(t) dt, l < n (conventions §8; lobe_weights). */
export function lobeWeights(s, n) {
  const rho = new Float64Array(n);
  rho[0] = 1;
  if (n > 1) rho[1] = (s + 1) / (s + 2);
  for (let l = 2; l < n; l++) rho[l] = rho[l - 2] * (s - l + 2) / (s + l + 1);
  return rho;
}

/** Fraction of the lobe's energy in the bands ≥ n (energy_beyond). */
export function energyBeyond(s, n) {
  const rho = lobeWeights(s, n);
  let kept = 0;
  for (let l = 0; l < n; l++) kept += (2 * l + 1) * rho[l] * rho[l];
  const total = (s + 1) ** 2 / (2 * Math.PI * (2 * s + 1));
  return Math.max(0, 1 - kept / (4 * Math.PI) / total);
}

/**
 * The table A_w = G_w·l: Float64Array of W × n² × 3, A[(w·n² + i)·3 + c] = Σ_j G_ij,w l_j,c over
 * the first k = min(n_light, n)² lighting coefficients (prt_cli/transport/glossy.py's
 * lighting_table). `index` (nnz × 3: i, j, w) and `value` (nnz) the sparse Gaunt coefficients,
 * `coeffs` the rotated lighting (flat n_light² × 3).
 */
export function transferTable(index, value, coeffs, n, lightBands, width) {
  const n2 = n * n, k = Math.min(lightBands, n) ** 2;
  const a = new Float64Array(width * n2 * 3);
  for (let e = 0; e < value.length; e++) {
    const j = index[3 * e + 1];
    if (j >= k) continue;
    const at = (index[3 * e + 2] * n2 + index[3 * e]) * 3, g = value[e];
    a[at] += g * coeffs[3 * j];
    a[at + 1] += g * coeffs[3 * j + 1];
    a[at + 2] += g * coeffs[3 * j + 2];
  }
  return a;
}

/**
 * The uniform buffer of the transfer pass: per group g of four lit planes one block of
 * 16·PLANES vec4, plane 4g + j's four numbers at vec4 j·4·PLANES + w (float32), each block
 * starting at a multiple of `stride` bytes. Lit plane L holds channel ⌊L/q⌋ (q = ⌈n²/4⌉),
 * coefficients 4(L mod q) … + 3.
 */
export function tableBlocks(table, n, width, planes, litPlanes, stride) {
  const n2 = n * n, q = Math.ceil(n2 / 4), groups = Math.ceil(litPlanes / 4);
  const out = new Float32Array(groups * stride / 4);
  for (let g = 0; g < groups; g++) {
    const base = g * stride / 4;
    for (let j = 0; j < 4; j++) {
      const plane = 4 * g + j;
      if (plane >= litPlanes) break;
      const ch = Math.floor(plane / q), b = plane - ch * q;
      for (let w = 0; w < width; w++) {
        const at = base + (j * 4 * planes + w) * 4;
        for (let c = 0; c < 4; c++) {
          const i = 4 * b + c;
          if (i < n2) out[at + c] = table[(w * n2 + i) * 3 + ch];
        }
      }
    }
  }
  return out;
}

export class Glossy {
  constructor(gl, scene, sources, pulled) {
    this.gl = gl;
    this.scene = scene;
    this.sources = sources;
    this.pulled = pulled;           // the glossy surface's corners (geometry.js)
    this.programs = new Map();
    this.transports = new Map();    // per transport index: its textures and framebuffers
    this.cpuMs = 0;                 // the table of the last lighting change (CPU)
  }

  /** Everything glossy needs that a browser may lack: float colour attachments. */
  check() {
    if (!this.gl.getExtension("EXT_color_buffer_float")) {
      throw new ViewerError("this browser cannot render into float textures " +
        "(EXT_color_buffer_float), which the glossy transfer pass needs; switch the glossy " +
        "part off (the checkbox) to see the diffuse part");
    }
  }

  pass(defines) {
    if (!this.programs.has(defines)) {
      const gl = this.gl, src = this.sources;
      const p = program(gl, HEADER + src["pass.vert"],
                        HEADER + defines + src["planar.glsl"] + src["transfer.frag"],
                        ["pass.vert", `transfer.frag (${defines.trim().replace(/\n/g, ", ")})`]);
      const block = gl.getUniformBlockIndex(p.program, "Table");
      if (block !== gl.INVALID_INDEX) gl.uniformBlockBinding(p.program, block, 1);
      gl.useProgram(p.program);
      for (const name of ["rows", "weights", "clusterLit"]) {
        if (p.u[`u_${name}`]) gl.uniform1i(p.u[`u_${name}`], UNIT[name]);
      }
      this.programs.set(defines, p);
    }
    return this.programs.get(defines);
  }

  /** Framebuffers writing groups of four planes of `tex` (layout L): [slice][group]. */
  targets(tex, L) {
    const gl = this.gl, out = [];
    for (let s = 0; s < L.slices; s++) {
      const row = [];
      for (let g = 0; g < Math.ceil(L.planes / 4); g++) {
        const fbo = gl.createFramebuffer();
        gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
        const buffers = [];
        for (let j = 0; j < 4; j++) {
          const plane = 4 * g + j;
          if (plane < L.planes) {
            gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + j, tex, 0,
                                       plane * L.slices + s);
            buffers.push(gl.COLOR_ATTACHMENT0 + j);
          } else {
            buffers.push(gl.NONE);
          }
        }
        gl.drawBuffers(buffers);
        if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) {
          throw new ViewerError("this browser cannot render the glossy transfer pass " +
            "(float texture-array layers as colour attachments)");
        }
        row.push(fbo);
      }
      out.push(row);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    return out;
  }

  /** The textures and framebuffers of glossy transport `ti` (made when first shown). */
  state(ti) {
    if (this.transports.has(ti)) return this.transports.get(ti);
    this.check();
    const gl = this.gl, t = this.scene.header.transports[ti], e = t.glossy, a = this.scene.arrays;
    const rowsL = e.rows.layout, litL = planarLayout(e.lit.count, e.lit.planes);
    const s = {
      entry: e, rowsL, litL,
      rows: planarTexture(gl, UNIT.rows, rowsL, a[e.rows.array]),
      lit: planarTexture(gl, UNIT.lit, litL, null),
      gaunt: { index: a[e.gaunt.index], value: a[e.gaunt.value] },
      key: null,
    };
    s.litTargets = this.targets(s.lit, litL);
    s.bytes = bytesOf(rowsL) + bytesOf(litL);
    if (e.form === "cpca") {
      s.weightsL = e.weights.layout;
      s.weights = planarTexture(gl, UNIT.weights, s.weightsL, a[e.weights.array]);
      s.clusterL = planarLayout(rowsL.count, e.lit.planes);
      s.clusterLit = planarTexture(gl, UNIT.clusterLit, s.clusterL, null);
      s.clusterTargets = this.targets(s.clusterLit, s.clusterL);
      s.bytes += bytesOf(s.weightsL) + bytesOf(s.clusterL);
    }
    const align = gl.getParameter(gl.UNIFORM_BUFFER_OFFSET_ALIGNMENT);
    const planes = Math.ceil(e.vis_coeffs / 4);
    s.planes = planes;
    s.blockBytes = 16 * planes * 16;
    s.stride = Math.ceil(s.blockBytes / align) * align;
    s.tableBuf = gl.createBuffer();
    gl.bindBuffer(gl.UNIFORM_BUFFER, s.tableBuf);
    gl.bufferData(gl.UNIFORM_BUFFER, Math.ceil(litL.planes / 4) * s.stride, gl.DYNAMIC_DRAW);
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
    this.transports.set(ti, s);
    return s;
  }

  /** Bytes of GPU textures glossy transport `ti` holds (with the shared geometry). */
  bytes(ti) {
    const s = this.transports.get(ti);
    return s ? s.bytes + this.pulled.bytes() : 0;
  }

  /** Render the lit texture of transport `ti` for the rotated lighting `coeffs` (flat
   *  n_light² × 3) of `lightBands` bands, when `key` changed. Returns whether it ran. */
  update(ti, coeffs, lightBands, key) {
    const s = this.state(ti);
    if (s.key === key) return false;
    const gl = this.gl, e = s.entry, n = e.bands;
    const t0 = performance.now();
    const table = transferTable(s.gaunt.index, s.gaunt.value, coeffs, n, lightBands, e.vis_coeffs);
    const blocks = tableBlocks(table, n, e.vis_coeffs, s.planes, s.litL.planes, s.stride);
    this.cpuMs = performance.now() - t0;
    gl.bindBuffer(gl.UNIFORM_BUFFER, s.tableBuf);
    gl.bufferSubData(gl.UNIFORM_BUFFER, 0, blocks);
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
    gl.disable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    // the transfer of every row: the vertices (raw) or the clusters' vectors (CPCA)
    const transfer = this.pass(`#define MODE 0\n#define PLANES ${s.planes}\n`);
    gl.useProgram(transfer.program);
    gl.activeTexture(gl.TEXTURE0 + UNIT.rows);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, s.rows);
    gl.uniform1i(transfer.u.u_count, s.rowsL.count);
    gl.uniform1i(transfer.u.u_rowSlices, s.rowsL.slices);
    const into = e.form === "cpca" ? [s.clusterTargets, s.clusterL] : [s.litTargets, s.litL];
    gl.bindVertexArray(this.emptyVao || (this.emptyVao = gl.createVertexArray()));
    into[0].forEach((groups, slice) => {
      gl.uniform1i(transfer.u.u_slice, slice);
      gl.viewport(0, 0, PLANAR_WIDTH, sliceHeight(into[1], slice));
      groups.forEach((fbo, g) => {
        gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
        gl.bindBufferRange(gl.UNIFORM_BUFFER, 1, s.tableBuf, g * s.stride, s.blockBytes);
        gl.drawArrays(gl.TRIANGLES, 0, 3);
      });
    });
    if (e.form === "cpca") {
      const wp = Math.ceil((e.components + 1) / 4);
      const combine = this.pass(`#define MODE 1\n#define COMPONENTS ${e.components}\n` +
                                `#define WEIGHT_PLANES ${wp}\n`);
      gl.useProgram(combine.program);
      gl.activeTexture(gl.TEXTURE0 + UNIT.weights);
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, s.weights);
      gl.activeTexture(gl.TEXTURE0 + UNIT.clusterLit);
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, s.clusterLit);
      gl.uniform1i(combine.u.u_count, s.litL.count);
      gl.uniform1i(combine.u.u_weightSlices, s.weightsL.slices);
      gl.uniform1i(combine.u.u_clusterSlices, s.clusterL.slices);
      gl.uniform1i(combine.u.u_litPlanes, s.litL.planes);
      s.litTargets.forEach((groups, slice) => {
        gl.uniform1i(combine.u.u_slice, slice);
        gl.viewport(0, 0, PLANAR_WIDTH, sliceHeight(s.litL, slice));
        groups.forEach((fbo, g) => {
          gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
          gl.uniform1i(combine.u.u_group, g);
          gl.drawArrays(gl.TRIANGLES, 0, 3);
        });
      });
    }
    gl.bindVertexArray(null);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.activeTexture(gl.TEXTURE0);
    s.key = key;
    return true;
  }

  /** The lit texture of transport `ti` as it stands (after update): {layout, data} with data
   *  a Float32Array of its layers in order, read through a pixel-pack buffer (`done` resolves
   *  once the GPU has written it: no stall). For tests. */
  async readLit(ti, done) {
    const gl = this.gl, s = this.transports.get(ti), L = s.litL;
    const layer = L.height * PLANAR_WIDTH * 4, buf = gl.createBuffer();
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, buf);
    gl.bufferData(gl.PIXEL_PACK_BUFFER, L.layers * layer * 4, gl.STREAM_READ);
    for (let plane = 0; plane < L.planes; plane++) {
      for (let slice = 0; slice < L.slices; slice++) {
        gl.bindFramebuffer(gl.READ_FRAMEBUFFER, s.litTargets[slice][plane >> 2]);
        gl.readBuffer(gl.COLOR_ATTACHMENT0 + (plane & 3));
        gl.readPixels(0, 0, PLANAR_WIDTH, L.height, gl.RGBA, gl.FLOAT,
                      (plane * L.slices + slice) * layer * 4);
      }
    }
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
    await done();
    const data = new Float32Array(L.layers * layer);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, buf);
    gl.getBufferSubData(gl.PIXEL_PACK_BUFFER, 0, data);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
    gl.deleteBuffer(buf);
    return { layout: L, data };
  }

  /** Bind what the glossy surface variant `p` reads for transport `ti` (after update), its
   *  corners' geometry included; returns the corners to draw. */
  bind(p, ti) {
    const gl = this.gl, s = this.transports.get(ti);
    const corners = this.pulled.bind(p);
    gl.activeTexture(gl.TEXTURE0 + UNIT.lit);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, s.lit);
    gl.activeTexture(gl.TEXTURE0);
    gl.uniform1i(p.u.u_lit, UNIT.lit);
    gl.uniform1i(p.u.u_litSlices, s.litL.slices);
    return corners;
  }
}
