// WebGL2 helpers shared by the renderer and the glossy passes: shader compilation with readable
// errors, programs with their uniforms by name, and the planar texture layout of per-row data.

export class ViewerError extends Error {}

/** Attribute locations of every program (the surface VAO's and the radiance pass's). */
export const ATTR = { position: 0, normal: 1, albedo: 2, uv: 3, vid: 4, radiance: 5, agree: 6,
                      backRadiance: 7 };

export const HEADER = "#version 300 es\nprecision highp float;\nprecision highp int;\n";

function compile(gl, type, source, name) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new ViewerError(`${name} does not compile: ${gl.getShaderInfoLog(s)}`);
  }
  return s;
}

/** A linked program {program, u: {uniform name: location}}; `feedback`: transform-feedback
 *  varyings (separate buffers). */
export function program(gl, vs, fs, names, feedback) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, vs, names[0]));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, fs, names[1]));
  for (const [name, loc] of Object.entries(ATTR)) gl.bindAttribLocation(p, loc, `a_${name}`);
  if (feedback) gl.transformFeedbackVaryings(p, feedback, gl.SEPARATE_ATTRIBS);
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) {
    throw new ViewerError(`${names.join(" + ")} do not link: ${gl.getProgramInfoLog(p)}`);
  }
  const uniforms = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const info = gl.getActiveUniform(p, i);
    const base = info.name.replace(/\[0\]$/, "");
    uniforms[base] = gl.getUniformLocation(p, info.name);
  }
  return { program: p, u: uniforms };
}

/** Rows per texture row and per slice side of the planar layout (planar.glsl). */
export const PLANAR_WIDTH = 2048;
export const SLICE_ROWS = PLANAR_WIDTH * PLANAR_WIDTH;

/** The planar layout of `count` rows of `planes` texels (prt_cli/viewer/glossy.py's
 *  PlanarLayout): {count, planes, slices, height, layers}. */
export function planarLayout(count, planes) {
  const slices = Math.max(1, Math.ceil(count / SLICE_ROWS));
  const height = slices > 1 ? PLANAR_WIDTH : Math.max(1, Math.ceil(count / PLANAR_WIDTH));
  return { count, planes, slices, height, layers: planes * slices };
}

/** Texture rows slice `s` of a layout covers (the viewport of a pass writing it). */
export function sliceHeight(L, s) {
  if (L.slices === 1) return L.height;
  return Math.min(PLANAR_WIDTH, Math.ceil((L.count - s * SLICE_ROWS) / PLANAR_WIDTH));
}

/**
 * The planar texels of per-row values: `planes` planes of `channels` numbers (3: RGB, 4:
 * RGBA) from a flat array of `count` rows × `width` numbers (row-major), zero-padded —
 * plane p takes numbers p·channels … of each row. Returns a typed array of `Type`.
 */
export function planarTexels(Type, values, count, width, planes, channels) {
  const L = planarLayout(count, planes);
  const layerSize = L.height * PLANAR_WIDTH * channels;
  const out = new Type(L.layers * layerSize);
  for (let p = 0; p < planes; p++) {
    const first = p * channels, take = Math.min(channels, width - first);
    for (let i = 0; i < count; i++) {
      const s = Math.floor(i / SLICE_ROWS);
      const at = (p * L.slices + s) * layerSize + (i - s * SLICE_ROWS) * channels;
      for (let c = 0; c < take; c++) out[at + c] = values[i * width + first + c];
    }
  }
  return out;
}

/** An RGBA32F (or `format`) 2-D texture array of a planar layout on `unit`, filled with `data`
 *  (or storage only). Returns the texture. */
export function planarTexture(gl, unit, L, data, format) {
  const f = format || { internal: gl.RGBA32F, format: gl.RGBA, type: gl.FLOAT };
  const tex = gl.createTexture();
  gl.activeTexture(gl.TEXTURE0 + unit);
  gl.bindTexture(gl.TEXTURE_2D_ARRAY, tex);
  gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, f.internal, PLANAR_WIDTH, L.height, L.layers);
  if (data) {
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, 0, PLANAR_WIDTH, L.height, L.layers,
                     f.format, f.type, data);
  }
  gl.activeTexture(gl.TEXTURE0);
  return tex;
}

export const bytesOf = (L, texelBytes = 16) => L.layers * L.height * PLANAR_WIDTH * texelBytes;

