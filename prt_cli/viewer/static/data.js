// Reading the viewer's data file (scene.prtv; written by prt_cli/viewer/data.py, whose
// docstring is the format): a 16-byte preamble (b"PRTV", uint32 version, uint32 header length,
// uint32 0), a JSON header, then little-endian arrays at 16-byte-aligned offsets, returned as
// zero-copy typed-array views. Every check a damaged or foreign file can fail says so in words.

import { MAX_BANDS } from "./shrotation.js";

export const DATA_VERSION = 4;

export class DataError extends Error {}

const DTYPES = {
  float32: Float32Array, float16: Uint16Array, uint32: Uint32Array, uint8: Uint8Array,
  float64: Float64Array, int32: Int32Array,
};

function fail(name, problem) {
  throw new DataError(`${name}: ${problem}`);
}

/** Fetch and parse `url`; resolves to {header, arrays, bytes} or rejects with a DataError. */
export async function loadScene(url, onProgress) {
  const name = url.split("/").pop();
  let response;
  try {
    response = await fetch(url, { cache: "no-cache" });
  } catch (err) {
    if (location.protocol === "file:") {
      fail(name, "cannot be read from a page opened as a file; serve this folder over HTTP " +
        "(prt view … --serve, or any static web server) and open its http:// address");
    }
    fail(name, `cannot be fetched (${err.message})`);
  }
  if (!response.ok) {
    fail(name, response.status === 404
      ? "not found next to index.html (HTTP 404): the viewer folder is incomplete; " +
        "write it again with prt view"
      : `cannot be fetched (HTTP ${response.status} ${response.statusText})`);
  }
  const buffer = await readBody(response, onProgress);
  return { ...parseScene(buffer, name), bytes: buffer.byteLength };
}

async function readBody(response, onProgress) {
  const total = Number(response.headers.get("Content-Length")) || 0;
  if (!response.body || !onProgress || !total) return response.arrayBuffer();
  const out = new Uint8Array(total);
  const reader = response.body.getReader();
  let got = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    if (got + value.length > total) return concatRest(out, got, value, reader);
    out.set(value, got);
    got += value.length;
    onProgress(got / total);
  }
  return got === total ? out.buffer : out.buffer.slice(0, got);
}

async function concatRest(head, got, value, reader) {
  const parts = [head.subarray(0, got), value];
  for (;;) {
    const { done, value: v } = await reader.read();
    if (done) break;
    parts.push(v);
  }
  return new Blob(parts).arrayBuffer();
}

/** Parse a data file already in memory: {header, arrays}. */
export function parseScene(buffer, name = "scene.prtv") {
  if (buffer.byteLength < 16) fail(name, `is not a prt viewer data file (${buffer.byteLength} bytes)`);
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== "PRTV") fail(name, "is not a prt viewer data file (no PRTV signature): damaged or foreign");
  const version = view.getUint32(4, true);
  if (version !== DATA_VERSION) {
    fail(name, `is viewer data version ${version}; this page reads version ${DATA_VERSION} — ` +
      "write the folder again with this prt");
  }
  const headLength = view.getUint32(8, true);
  if (16 + headLength > buffer.byteLength) fail(name, "is truncated (its header runs past the end)");
  let header;
  try {
    header = JSON.parse(new TextDecoder("utf-8", { fatal: true }).decode(
      new Uint8Array(buffer, 16, headLength)));
  } catch (err) {
    fail(name, `has a damaged header (${err.message})`);
  }
  if (!header || header.format !== "prt-view") fail(name, "has no prt-view header");
  const base = 16 + headLength;
  const arrays = {};
  for (const [key, spec] of Object.entries(header.arrays || {})) {
    const Type = DTYPES[spec.dtype];
    if (!Type) fail(name, `array ${key} has an unknown type ${spec.dtype}`);
    const count = spec.shape.reduce((a, b) => a * b, 1);
    const offset = base + spec.offset;
    if (spec.bytes !== count * Type.BYTES_PER_ELEMENT || offset % Type.BYTES_PER_ELEMENT) {
      fail(name, `array ${key} has an inconsistent size or alignment`);
    }
    if (offset + spec.bytes > buffer.byteLength) {
      fail(name, `is truncated: array ${key} runs past the end of the file ` +
        `(${buffer.byteLength} bytes, needs ${offset + spec.bytes})`);
    }
    arrays[key] = new Type(buffer, offset, count);
    arrays[key].shape = spec.shape;
  }
  checkScene(header, arrays, name);
  return { header, arrays };
}

function checkScene(h, a, name) {
  const need = (key, cols) => {
    if (!a[key]) fail(name, `has no ${key} array`);
    const s = a[key].shape;
    if (cols !== undefined && (s.length !== 2 || s[1] !== cols)) {
      fail(name, `array ${key} must have ${cols} columns, has shape ${JSON.stringify(s)}`);
    }
    return s[0];
  };
  const drawn = need("position", 3);
  if (need("normal", 3) !== drawn) fail(name, "normal and position disagree in length");
  need("index", 3);
  if (!h.mesh || !h.view || !Array.isArray(h.transports) || !Array.isArray(h.lightings)) {
    fail(name, "header lacks the mesh, view, transports or lightings");
  }
  if (!h.transports.length || !h.lightings.length) fail(name, "holds no transport or no lighting");
  const idx = a.index;
  let max = 0;
  for (let i = 0; i < idx.length; i++) if (idx[i] > max) max = idx[i];
  if (idx.length && max >= drawn) fail(name, `a triangle uses vertex ${max} of ${drawn}`);
  if (h.texture) {
    need("uv", 2);
    if (!a.texture) fail(name, "has no texture array");
  } else if (need("albedo", 3) !== drawn) {
    fail(name, "albedo and position disagree in length");
  }
  const vertices = h.mesh.vertices;
  if (a.vid) {
    for (let i = 0; i < a.vid.length; i++) {
      if (a.vid[i] >= vertices) fail(name, `vertex row ${a.vid[i]} is beyond the ${vertices} vertices`);
    }
  } else if (drawn !== vertices) {
    fail(name, "drawn vertices differ from the mesh's but no vid array maps them");
  }
  const texels = (arrayName, L, what, rows = vertices) => {
    const arr = a[arrayName];
    if (!arr) fail(name, `has no ${arrayName} array for ${what}`);
    const s = arr.shape;
    if (s[0] !== L.layers || s[1] !== L.height || s[2] !== L.width || s[3] !== 4 ||
        L.per_row * L.stride !== L.width ||
        L.layers * L.height * L.per_row < rows) {
      fail(name, `${what}: its texture layout does not fit its array`);
    }
  };
  for (const t of h.transports) {
    // a per-texel transport's rows are its atlas's covered texels (conventions §11)
    const rows = t.texel ? t.texel.rows : vertices;
    if (t.texel) checkAtlas(t, a, h.mesh.faces, (problem) => fail(name, `transport ${t.name}: ${problem}`));
    texels(t.array, t.layout, `transport ${t.name}`, rows);
    if (t.bands < 1 || t.bands > MAX_BANDS || t.coeffs !== t.bands * t.bands) {
      fail(name, `transport ${t.name} has ${t.coeffs} coefficients, not 1 to ${MAX_BANDS} bands`);
    }
    if (t.glossy) checkGlossy(t, a, rows, (problem) => fail(name, `transport ${t.name}: ${problem}`));
    if (!t.lights) fail(name, `transport ${t.name} does not say how lights combine with it`);
    // each side (the front, a two-sided bake's back): its transport and the part the
    // lights' bounce light goes through
    for (const [side, what] of [[t, ""], [t.back, "the back of "]]) {
      if (!side) continue;
      if (side !== t) texels(side.array, side.layout, `${what}transport ${t.name}`, rows);
      if (side.direct) {
        texels(side.direct.array, side.direct.layout, `the direct part of ${what}transport ${t.name}`, rows);
        if (side.direct.layout.stride !== Math.ceil(t.coeffs / 4)) {
          fail(name, `the direct part of ${what}transport ${t.name} has ${side.direct.layout.stride} texels a vertex`);
        }
      }
      const ind = side.lights_indirect;
      if (ind) {
        texels(ind.array, ind.layout, `the lights' indirect part of ${what}transport ${t.name}`, rows);
        if (ind.coeffs !== ind.bands * ind.bands || ind.bands <= t.bands || ind.bands > MAX_BANDS ||
            ind.layout.stride !== (t.per_channel ? 3 : 1) * Math.ceil(ind.coeffs / 4)) {
          fail(name, `the lights' indirect part of ${what}transport ${t.name} is not ${t.bands}+ bands`);
        }
      }
    }
  }
  const most = Math.max(...h.transports.map((t) => Math.max(t.bands, t.lights.bands || 0)));
  for (const l of h.lightings) {
    if (!Array.isArray(l.coeffs) || l.coeffs.length !== l.bands * l.bands ||
        l.bands < 1 || l.bands > MAX_BANDS) {
      fail(name, `lighting ${l.name} must hold n² coefficients of 1 to ${MAX_BANDS} bands`);
    }
    if (!Array.isArray(l.lights)) fail(name, `lighting ${l.name} has no list of lights`);
    if (l.lights.length) {
      const n = Math.min(MAX_BANDS, Math.max(l.bands, most));
      if (!Array.isArray(l.lights_sh) || l.lights_sh.length !== n * n) {
        fail(name, `lighting ${l.name} must hold its lights' SH (${n * n} coefficients)`);
      }
    }
  }
}

/** The atlas of a per-texel transport entry against its arrays (prt_cli/viewer/texel.py):
 *  an N × N texel → row map of rows below P (or −1), every face corner's atlas UV. */
function checkAtlas(t, a, faces, fail) {
  const e = t.texel, map = a[e.map], uv = a[e.corner_uv];
  if (!map || map.shape.length !== 2 || map.shape[0] !== e.size || map.shape[1] !== e.size) {
    fail(`its atlas map ${e.map} is not ${e.size}×${e.size}`);
  }
  if (!uv || uv.length !== faces * 6) fail(`its atlas UVs ${e.corner_uv} are not 3 a face`);
  for (let i = 0; i < map.length; i++) {
    if (map[i] < -1 || map[i] >= e.rows) fail(`its atlas map names row ${map[i]} of ${e.rows}`);
  }
}

/** The glossy part of a transport entry against its arrays (prt_cli/viewer/glossy.py). */
function checkGlossy(t, a, vertices, fail) {
  const e = t.glossy;
  const planar = (key, L, count, planes) => {
    const arr = a[key];
    if (!arr) fail(`has no ${key} array`);
    const s = arr.shape;
    if (!L || L.count !== count || L.planes !== planes || s[0] !== L.layers ||
        s[1] !== L.height || s[2] !== 2048 || s[3] !== 4 || L.layers !== L.planes * L.slices ||
        L.height * 2048 * L.slices < count) {
      fail(`${key}: its planar layout does not fit its array`);
    }
  };
  const n = e.bands, w = (2 * n - 1) ** 2;
  if (n !== t.bands || e.vis_coeffs !== w || n < 2 || n > 8) {
    fail(`its glossy part is not ${t.bands}-band transfer of 2 to 8 bands`);
  }
  if (e.lit.count !== vertices || e.lit.planes !== 3 * Math.ceil(n * n / 4)) {
    fail("its lit layout does not fit its vertices");
  }
  const rows = e.form === "cpca" ? e.clusters * (e.components + 1) : vertices;
  planar(e.rows.array, e.rows.layout, rows, Math.ceil(w / 4));
  if (e.form === "cpca") {
    planar(e.weights.array, e.weights.layout, vertices, Math.ceil((e.components + 1) / 4));
    const wt = a[e.weights.array];
    for (let v = 0; v < vertices; v++) {
      const k = wt[Math.floor(v / 4194304) * e.weights.layout.height * 8192 + (v % 4194304) * 4];
      if (!(k >= 0 && k < e.clusters && Number.isInteger(k))) fail(`vertex ${v} has no cluster`);
    }
  } else if (e.form !== "raw") {
    fail(`its glossy form ${e.form} is unknown`);
  }
  const gi = a[e.gaunt.index], gv = a[e.gaunt.value];
  if (!gi || !gv || gv.length !== e.gaunt.count || gi.length !== 3 * e.gaunt.count) {
    fail("has no Gaunt coefficients of its bands");
  }
  for (let k = 0; k < gi.length; k += 3) {
    if (gi[k] >= n * n || gi[k + 1] >= n * n || gi[k + 2] >= w) fail("a Gaunt index is out of range");
  }
  if (!(Array.isArray(e.specular) && e.specular.length === 3 && e.exponent > 0)) {
    fail("its glossy lobe has no specular colour or exponent");
  }
}
