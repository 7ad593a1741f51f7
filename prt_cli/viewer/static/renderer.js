// WebGL2: the scene's buffers and textures, and one frame = (radiance pass and shadow passes,
// when the lighting or its rotation changed) → surface → background, all in raw WebGL2.
//
// The radiance pass (radiance.vert) computes every drawn vertex's exit radiance Σ l·T into a
// buffer by transform feedback; the surface pass reads it as an attribute. Orbiting the
// camera redraws the surface only; turning the light re-runs the radiance pass (one vertex
// shader invocation per vertex, not per triangle corner) and the shadow maps (shadows.js).
// A glossy transport's radiance pass also computes M_p·l per vertex (glossy.js), and its
// surface is the glossy variant of surface.vert/.frag, drawn unindexed.
//
// Split-off lights (conventions §7) follow prt render's shader for each transport (the data
// file's `lights` entry): their direct light per pixel, shadowed unless the bake is
// `unshadowed`; their own SH l_L (rotated with the lighting) through the indirect part T − T⁰
// of a transport that keeps its direct part; and in the SH background, which shows the whole
// map (l + l_L, all the lighting's bands).
//
// Texture units: 0 transport (RGBA32F texture array, texelFetch), 1 albedo texture,
// 2 shadow maps with depth comparison (hardware 2×2 PCF), 3 the same maps read raw (blocker
// search), 4 the lat-long environment, 5 the SH background's grid (RGB32F, texelFetch +
// bilinear in the shader), 6 the direct part T⁰ of the transport shown, 7–12 the glossy
// passes' (glossy.js); a per-texel transport's: 10 its corners' atlas UVs (while the surface
// draws), 13 its texel → row map, 14 and 15 its rows' radiance (front, back). Units that a scene does not use hold a 1×1 placeholder of the right
// type, so no draw ever samples an incomplete texture. The rotated lighting reaches the
// radiance pass in two uniform buffers (bindings 2 and 3), the glossy table the transfer
// pass in another (binding 1).

import { lookAt, viewProjection, depthRange, sub } from "./camera.js";
import { rotateCoeffs } from "./shrotation.js";
import { shGrid, GRID_WIDTH, GRID_HEIGHT } from "./shgrid.js";
import { ATTR, HEADER, PLANAR_WIDTH, ViewerError, bytesOf, planarLayout, planarTexels,
         planarTexture, program } from "./glutil.js";
import { Glossy, lobeWeights, shConstants } from "./glossy.js";
import { PulledGeometry, copyIntoPlane } from "./geometry.js";
import { PassTimer } from "./timing.js";
import { SHADOW_TAPS, ShadowMaps } from "./shadows.js";

export { ViewerError };

const TONEMAPS = { clamp: 0, reinhard: 1, aces: 2 };
const BACKGROUNDS = { color: 0, env: 1, sh: 2, transparent: -1 };
/** The radiance pass's two uniform blocks (radiance.vert), `Lighting` and `LightsSH`, each 3 ×
 *  `perChannel` vec4: coefficient i of channel c at vec4 c·perChannel + ⌊i/4⌋. `Lighting`
 *  holds the first `count` coefficients of l — of l + l_L when the lights' SH goes through
 *  T − T⁰ (`mode` 1; sums in float64, then float32: prt render's float32(l + l_L)) — and
 *  `LightsSH` the first `extraCount` of l_L (`mode` 1 or 2, else zeros). */
function lightingBlocks(rotated, lightsSH, count, perChannel, mode, extraCount) {
  const light = new Float32Array(3 * perChannel * 4), extra = new Float32Array(3 * perChannel * 4);
  const at = (i, c) => (c * perChannel + (i >> 2)) * 4 + (i & 3);
  for (let i = 0; i < count; i++) {
    for (let c = 0; c < 3; c++) {
      light[at(i, c)] = rotated[i * 3 + c] + (mode === 1 ? lightsSH[i * 3 + c] : 0);
    }
  }
  if (mode) {
    for (let i = 0; i < extraCount; i++) {
      for (let c = 0; c < 3; c++) extra[at(i, c)] = lightsSH[i * 3 + c];
    }
  }
  return [light, extra];
}

export class Renderer {
  constructor(gl, scene, sources) {
    this.gl = gl;
    this.scene = scene;
    this.header = scene.header;
    const h = this.header;
    this.width = h.view.width;
    this.height = h.view.height;
    this.checkLimits();
    // the arrays' positions are relative to this world point (data.py): cameras and lights
    // are moved by it in float64 before any matrix is made
    this.frameOrigin = h.mesh.frame_origin;
    // vec4 per channel of the lighting blocks: the most coefficients a transport uses (its
    // lights' indirect part at more bands included)
    this.channelVec4 = Math.max(1, ...h.transports.map((t) => Math.ceil(
      Math.max(t.coeffs, t.lights_indirect ? t.lights_indirect.coeffs : 0) / 4)));
    this.radiance = program(gl, `${HEADER}#define CHANNEL_VEC4 ${this.channelVec4}\n${sources["radiance.vert"]}`,
                            HEADER + sources["radiance.frag"], ["radiance.vert", "radiance.frag"],
                            ["v_radiance"]);
    this.lightingBufs = ["Lighting", "LightsSH"].map((name, binding) => {
      const block = gl.getUniformBlockIndex(this.radiance.program, name);
      if (block === gl.INVALID_INDEX) throw new ViewerError(`radiance.vert has no ${name} block`);
      gl.uniformBlockBinding(this.radiance.program, block, binding + 2);
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.UNIFORM_BUFFER, buf);
      gl.bufferData(gl.UNIFORM_BUFFER, 3 * this.channelVec4 * 16, gl.DYNAMIC_DRAW);
      return buf;
    });
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
    this.pulled = new PulledGeometry(gl, scene);    // the unindexed surface's corners
    this.glossy = h.transports.some((t) => t.glossy) ? new Glossy(gl, scene, sources, this.pulled)
      : null;
    this.sources = sources;
    this.surfaces = new Map();      // variants by split-off lights or not (surfaceProgram)
    // one background program per kind (colour, env, sh): no branch between them per pixel
    this.backgrounds = [0, 1, 2].map((kind) => program(
      gl, HEADER + sources["background.vert"],
      `${HEADER}#define KIND ${kind}\n${sources["common.glsl"]}\n${sources["background.frag"]}`,
      ["background.vert", `background.frag (KIND ${kind})`]));
    this.shadow = program(gl, HEADER + sources["shadow.vert"], HEADER + sources["shadow.frag"],
                          ["shadow.vert", "shadow.frag"]);
    this.buildGeometry();
    this.buildTextures();
    this.transportTextures = new Map();
    this.cache = {};
    this.radianceKey = null;
    this.frames = 0;
    this.timer = new PassTimer(gl);
    this.syncPasses = false;        // benchmarks: wait for each part of a frame (passMs)
    this.passMs = {};
    this.copiedKey = null;
  }

  checkLimits() {
    const gl = this.gl, h = this.header;
    const maxTex = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    const maxLayers = gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS);
    const vp = gl.getParameter(gl.MAX_VIEWPORT_DIMS);
    if (this.width > vp[0] || this.height > vp[1]) {
      throw new ViewerError(`the canvas is ${this.width}×${this.height}, larger than this ` +
        `browser's ${vp[0]}×${vp[1]} limit; write the viewer with a smaller --width/--height`);
    }
    for (const t of h.transports) {
      const sides = [t, t.back].filter(Boolean);
      const layouts = sides.flatMap((x) => [x.layout, x.direct && x.direct.layout,
                                             x.lights_indirect && x.lights_indirect.layout]);
      for (const L of layouts.filter(Boolean)) {
        if (L.width > maxTex || L.height > maxTex || L.layers > maxLayers) {
          throw new ViewerError(`transport ${t.name} needs a ${L.width}×${L.height}` +
            `×${L.layers} texture array; this browser allows ${maxTex}×${maxTex}×${maxLayers}`);
        }
      }
    }
    const maps = [["texture", h.texture], ["environment map", h.env],
                  ...h.lightings.map((l) => ["environment map", l.env])];
    for (const [what, spec] of maps) {
      if (spec && Math.max(spec.width, spec.height) > maxTex) {
        throw new ViewerError(`the ${what} is ${spec.width}×${spec.height}; this browser's ` +
          `textures are at most ${maxTex}×${maxTex}`);
      }
    }
  }

  buildGeometry() {
    const gl = this.gl, a = this.scene.arrays;
    const buffer = (data, usage = gl.STATIC_DRAW) => {
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, data, usage);
      return buf;
    };
    const attrib = (buf, name, size, integer) => {
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.enableVertexAttribArray(ATTR[name]);
      if (integer) gl.vertexAttribIPointer(ATTR[name], size, gl.UNSIGNED_INT, 0, 0);
      else gl.vertexAttribPointer(ATTR[name], size, gl.FLOAT, false, 0, 0);
    };
    this.drawn = a.position.length / 3;
    const position = buffer(a.position), normal = buffer(a.normal);
    const albedo = a.albedo ? buffer(a.albedo) : null;
    const uv = a.uv ? buffer(a.uv) : null;
    const vid = a.vid ? buffer(a.vid) : null;
    // whole rows of 2048 texels, so the glossy surface can copy it into a texture
    this.radianceBuf = buffer(Math.ceil(this.drawn / PLANAR_WIDTH) * PLANAR_WIDTH * 16,
                              gl.DYNAMIC_COPY);
    // the backs' radiance of a two-sided per-vertex bake (conventions §12)
    const twoSided = this.header.transports.some((t) => t.back && !t.texel);
    this.backRadianceBuf = twoSided ? buffer(this.drawn * 16, gl.DYNAMIC_COPY) : null;
    // whether each triangle's winding agrees with its front, at its last corner (data.py)
    const agree = a.agree ? buffer(a.agree) : null;
    // the surface pass
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    attrib(position, "position", 3);
    attrib(normal, "normal", 3);
    if (albedo) attrib(albedo, "albedo", 3);
    if (uv) attrib(uv, "uv", 2);
    attrib(this.radianceBuf, "radiance", 4);
    if (this.backRadianceBuf) attrib(this.backRadianceBuf, "backRadiance", 4);
    if (agree) attrib(agree, "agree", 1);
    const ibuf = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibuf);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, a.index, gl.STATIC_DRAW);
    this.indexCount = a.index.length;
    // the radiance pass: one point per drawn vertex, its albedo and transport row
    this.radianceVao = gl.createVertexArray();
    gl.bindVertexArray(this.radianceVao);
    if (albedo) attrib(albedo, "albedo", 3);
    if (vid) attrib(vid, "vid", 1, true);
    gl.bindVertexArray(null);
    // attributes a scene does not have read these constants
    if (!albedo) gl.vertexAttrib3f(ATTR.albedo, 1, 1, 1);
    if (!uv) gl.vertexAttrib2f(ATTR.uv, 0, 0);
    if (!vid) gl.vertexAttribI4ui(ATTR.vid, 0, 0, 0, 0);
    if (!agree) gl.vertexAttrib1f(ATTR.agree, this.header.mesh.winding === "disagrees" ? 0 : 1);
    if (!this.backRadianceBuf) gl.vertexAttrib4f(ATTR.backRadiance, 0, 0, 0, 1);
    this.feedback = gl.createTransformFeedback();
    this.emptyVao = gl.createVertexArray();
  }

  buildTextures() {
    const gl = this.gl, a = this.scene.arrays, h = this.header;
    // albedo texture (unit 1)
    this.albedoTex = gl.createTexture();
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.albedoTex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    if (h.texture) {
      const { width: w, height: ht, format } = h.texture;
      if (format === "srgb8") {
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.SRGB8_ALPHA8, w, ht, 0, gl.RGBA, gl.UNSIGNED_BYTE, a.texture);
      } else {
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA16F, w, ht, 0, gl.RGBA, gl.HALF_FLOAT, a.texture);
      }
      // prt_cli/texture.py's sample_uv: bilinear, repeat-wrapped, no mipmaps
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
    } else {
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, 1, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE,
                    new Uint8Array([255, 255, 255, 255]));
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    }
    // environment (unit 4): float32 texels, filtered in the shader exactly as prt does
    // (--env serves every lighting; a lighting's own map, the one it was projected from,
    // serves it alone: one texture per array)
    const envTexture = (spec) => {
      const tex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE4);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      if (spec) {
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB32F, spec.width, spec.height, 0, gl.RGB, gl.FLOAT, a[spec.array]);
      } else {
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB32F, 1, 1, 0, gl.RGB, gl.FLOAT, new Float32Array(3));
      }
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      return tex;
    };
    this.envTex = envTexture(h.env);
    const own = {};
    this.envTexOf = h.lightings.map((l) => (!h.env && l.env
      ? (own[l.env.array] ??= envTexture(l.env)) : this.envTex));
    gl.activeTexture(gl.TEXTURE4);
    gl.bindTexture(gl.TEXTURE_2D, this.envTex);
    // the SH background's grid (unit 5), filled when first shown
    this.shGridTex = gl.createTexture();
    gl.activeTexture(gl.TEXTURE5);
    gl.bindTexture(gl.TEXTURE_2D, this.shGridTex);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGB32F, GRID_WIDTH, GRID_HEIGHT + 2);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    this.shGridKey = null;
    this.shadows = new ShadowMaps(gl, h, this.shadow);
    // the direct part T⁰ or the indirect part at more bands (unit 6): a placeholder until a
    // transport that has one is shown
    this.directPlaceholder = gl.createTexture();
    gl.activeTexture(gl.TEXTURE6);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.directPlaceholder);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA32F, 1, 1, 1, 0, gl.RGBA, gl.FLOAT, new Float32Array(4));
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    // the transport (unit 0) is uploaded on first use
    gl.activeTexture(gl.TEXTURE0);
    // samplers of each program
    gl.useProgram(this.radiance.program);
    gl.uniform1i(this.radiance.u.u_transport, 0);
    gl.uniform1i(this.radiance.u.u_extra, 6);
    gl.useProgram(this.backgrounds[1].program);
    gl.uniform1i(this.backgrounds[1].u.u_map, 4);
    gl.useProgram(this.backgrounds[2].program);
    gl.uniform1i(this.backgrounds[2].u.u_map, 5);
  }

  /** The surface program for this scene's texturing, with or without split-off lights, and
   *  with the glossy term of `glossyBands` bands (0: none), with the backs' own transport
   *  (`twoSided`) or black backs — compiled when first needed: each variant interpolates only
   *  what it uses. */
  surfaceProgram(lights, glossyBands = 0, twoSided = false, texel = false) {
    const key = `${lights ? 1 : 0}|${glossyBands}|${twoSided ? 1 : 0}|${texel ? 1 : 0}`;
    if (!this.surfaces.has(key)) {
      const gl = this.gl, src = this.sources;
      const defs = `#define TEXTURED ${this.header.texture ? 1 : 0}\n#define LIGHTS ${lights ? 1 : 0}\n` +
        `#define GLOSSY ${glossyBands ? 1 : 0}\n#define TWO_SIDED ${twoSided ? 1 : 0}\n` +
        `#define TEXEL ${texel ? 1 : 0}\n` +
        (glossyBands ? `#define GLOSSY_BANDS ${glossyBands}\n` : "");
      const glossy = glossyBands ? shConstants(glossyBands) + src["sh.glsl"] +
        src["transfer_vertex.glsl"] : "";
      const p = program(gl, HEADER + defs + src["planar.glsl"] + src["surface.vert"],
                        HEADER + defs + src["common.glsl"] + "\n" + SHADOW_TAPS + src["planar.glsl"] +
                        (texel ? src["atlas.glsl"] : "") + glossy +
                        src["surface.frag"],
                        ["surface.vert", `surface.frag (${defs.trim().replace(/\n/g, ", ")})`]);
      gl.useProgram(p.program);
      gl.uniform1i(p.u.u_albedoTex, 1);
      gl.uniform1i(p.u.u_shadow, 2);
      gl.uniform1i(p.u.u_shadowDepth, 3);
      if (texel) {
        gl.uniform1i(p.u.u_cornerUV, 10);
        gl.uniform1i(p.u.u_atlasRows, 13);
        gl.uniform1i(p.u.u_rowLight, 14);
        if (p.u.u_backRowLight) gl.uniform1i(p.u.u_backRowLight, 15);
      }
      this.surfaces.set(key, p);
    }
    return this.surfaces.get(key);
  }

  /** The RGBA32F texture array `name` laid out as `L` (uploaded once, when first shown, to
   *  texture `unit`, which it stays bound to). */
  texelArray(name, L, unit) {
    const gl = this.gl;
    gl.activeTexture(gl.TEXTURE0 + unit);
    if (!this.transportTextures.has(name)) {
      const tex = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, tex);
      gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA32F, L.width, L.height, L.layers, 0, gl.RGBA,
                    gl.FLOAT, this.scene.arrays[name]);
      this.transportTextures.set(name, tex);
    }
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.transportTextures.get(name));
    gl.activeTexture(gl.TEXTURE0);
  }

  /** Lighting `i` under rotation `r`: {coeffs, lightsSH} (flat n² × 3 Float64Arrays, lightsSH
   *  null without lights), both turned by the same exact SH rotation (cached while they stay). */
  rotated(i, r) {
    const key = `${i}|${r.join(",")}`;
    if (this.cache.key !== key) {
      const l = this.header.lightings[i];
      const t0 = performance.now();
      const coeffs = rotateCoeffs(l.coeffs.flat(), r, 3);
      const lightsSH = l.lights.length ? rotateCoeffs(l.lights_sh.flat(), r, 3) : null;
      this.cache = { key, coeffs, lightsSH };
      this.rotationMs = performance.now() - t0;
    }
    return this.cache;
  }

  /** The buffers and textures of the per-texel rows' radiance (front and back), sized for
   *  the most rows of the scene's per-texel transports (made on first use). */
  rowTargets() {
    if (this.rows) return this.rows;
    const gl = this.gl, h = this.header;
    const texels = h.transports.filter((t) => t.texel);
    const most = Math.max(...texels.map((t) => t.texel.rows)), L = planarLayout(most, 1);
    const make = () => {
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, L.slices * L.height * PLANAR_WIDTH * 16, gl.DYNAMIC_COPY);
      gl.bindBuffer(gl.ARRAY_BUFFER, null);
      return buf;
    };
    const twoSided = texels.some((t) => t.back);
    this.rows = { L, buf: make(), tex: planarTexture(gl, 14, L, null),
                  backBuf: twoSided ? make() : null,
                  backTex: planarTexture(gl, 15, twoSided ? L : planarLayout(1, 1), null) };
    this.rows.bytes = (twoSided ? 4 : 2) * bytesOf(L);
    return this.rows;
  }

  /** The atlas of per-texel transport `t` on the GPU (made when first shown, shared by the
   *  transports of the same atlas): its texel → row map (R32I) and its corners' atlas UVs
   *  (planar, one corner a row). */
  atlas(t) {
    const gl = this.gl, a = this.scene.arrays, e = t.texel;
    this.atlases ??= new Map();
    if (!this.atlases.has(e.map)) {
      const map = gl.createTexture();
      gl.activeTexture(gl.TEXTURE13);
      gl.bindTexture(gl.TEXTURE_2D, map);
      gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.R32I, e.size, e.size, 0, gl.RED_INTEGER, gl.INT, a[e.map]);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      const corners = a[e.corner_uv].length / 2, L = planarLayout(corners, 1);
      const uv = planarTexture(gl, 10, L, planarTexels(Float32Array, a[e.corner_uv], corners, 2, 1, 4));
      gl.activeTexture(gl.TEXTURE0);
      this.atlases.set(e.map, { map, uv, L, bytes: 4 * e.size * e.size + bytesOf(L) });
    }
    return this.atlases.get(e.map);
  }

  /** Bind what the per-texel surface variant `p` reads for transport `t`. */
  bindTexel(p, t) {
    const gl = this.gl, at = this.atlas(t), r = this.rowTargets();
    gl.activeTexture(gl.TEXTURE10);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, at.uv);
    gl.activeTexture(gl.TEXTURE13);
    gl.bindTexture(gl.TEXTURE_2D, at.map);
    gl.activeTexture(gl.TEXTURE14);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, r.tex);
    gl.activeTexture(gl.TEXTURE15);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, r.backTex);
    gl.activeTexture(gl.TEXTURE0);
    gl.uniform1i(p.u.u_cornerSlices, at.L.slices);
    gl.uniform1i(p.u.u_atlasSize, t.texel.size);
    gl.uniform1i(p.u.u_rowSlices, planarLayout(t.texel.rows, 1).slices);
  }

  /** Exit radiance of every drawn vertex for transport `view.transport` and the rotated
   *  lighting `rot` (:meth:`rotated`), by transform feedback into the radiance buffer (when
   *  they changed). */
  updateRadiance(view, rot) {
    const key = `${view.transport}|${view.lighting}|${view.rotation.join(",")}`;
    if (this.radianceKey === key) return false;
    const gl = this.gl, h = this.header;
    const t = h.transports[view.transport], lt = h.lightings[view.lighting];
    gl.useProgram(this.radiance.program);
    const k = Math.min(lt.bands, t.bands) ** 2;
    if (t.texel) {
      // per texel: every row's Σ l·T (no albedo: the fragment multiplies its own), copied
      // into the rows' textures the surface reads through the atlas
      const r = this.rowTargets();
      this.radiancePass(t, t, rot, k, r.buf, t.texel.rows, true);
      copyIntoPlane(gl, 14, r.tex, planarLayout(t.texel.rows, 1), 0, r.buf);
      if (t.back) {
        this.radiancePass(t, t.back, rot, k, r.backBuf, t.texel.rows, true);
        copyIntoPlane(gl, 15, r.backTex, planarLayout(t.texel.rows, 1), 0, r.backBuf);
      }
    } else {
      this.radiancePass(t, t, rot, k, this.radianceBuf, this.drawn);
      if (t.back) this.radiancePass(t, t.back, rot, k, this.backRadianceBuf, this.drawn);
    }
    this.radianceKey = key;
    return true;
  }

  /** One run of the radiance pass over `count` points into `buffer`: side `side` of
   *  transport `t` (its front: `t` itself; a two-sided bake's back: `t.back`) — its
   *  transport and what the lights' bounce light goes through there (data.py: side_entry) —
   *  under the rotated lighting `rot` over its first `k` coefficients. `rows`: the points are
   *  a per-texel transport's rows (row = point, no albedo), not the drawn vertices. */
  radiancePass(t, side, rot, k, buffer, count, rows = false) {
    const gl = this.gl, h = this.header, u = this.radiance.u;
    this.texelArray(side.array, side.layout, 0);
    const lights = Boolean(t.lights.bounce && rot.lightsSH);
    const extra = !lights ? null : side.lights_indirect ? [2, side.lights_indirect]
      : side.direct ? [1, side.direct] : null;
    const mode = extra ? extra[0] : 0;
    let extraCount = 0;
    if (extra) {
      const L = extra[1].layout;
      this.texelArray(extra[1].array, L, 6);
      gl.uniform1i(u.u_extraStride, L.stride);
      gl.uniform1i(u.u_extraPerRow, L.per_row);
      gl.uniform1i(u.u_extraRowsPerLayer, L.height);
      extraCount = mode === 2 ? extra[1].coeffs : k;
      const perChannel = mode === 2 && t.per_channel;
      gl.uniform1i(u.u_extraPerChannel, perChannel ? 1 : 0);
      gl.uniform1i(u.u_extraChannelTexels, Math.ceil((mode === 2 ? extra[1].coeffs : t.coeffs) / 4));
      gl.uniform1i(u.u_extraTexels, Math.ceil(extraCount / 4));
    }
    gl.uniform1i(u.u_extraMode, mode);
    lightingBlocks(rot.coeffs, rot.lightsSH, k, this.channelVec4, mode, extraCount).forEach((b, i) => {
      gl.bindBuffer(gl.UNIFORM_BUFFER, this.lightingBufs[i]);
      gl.bufferSubData(gl.UNIFORM_BUFFER, 0, b);
      gl.bindBufferBase(gl.UNIFORM_BUFFER, i + 2, this.lightingBufs[i]);
    });
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
    gl.uniform1i(u.u_stride, side.layout.stride);
    gl.uniform1i(u.u_perRow, side.layout.per_row);
    gl.uniform1i(u.u_rowsPerLayer, side.layout.height);
    gl.uniform1i(u.u_channelTexels, Math.ceil(t.coeffs / 4));
    gl.uniform1i(u.u_texels, Math.ceil(k / 4));
    gl.uniform1i(u.u_perChannel, t.per_channel ? 1 : 0);
    gl.uniform1i(u.u_split, !rows && h.mesh.split ? 1 : 0);
    gl.uniform1i(u.u_textured, rows || h.texture ? 1 : 0);
    gl.bindVertexArray(rows ? this.emptyVao : this.radianceVao);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, this.feedback);
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, buffer);
    gl.enable(gl.RASTERIZER_DISCARD);
    gl.beginTransformFeedback(gl.POINTS);
    gl.drawArrays(gl.POINTS, 0, count);
    gl.endTransformFeedback();
    gl.disable(gl.RASTERIZER_DISCARD);
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, null);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, null);
    gl.bindVertexArray(null);
  }

  /** Tabulate the SH background of the rotated lighting `rot` (:meth:`rotated`): its
   *  coefficients over all their bands (the map without the lights split off it, which the
   *  background shader draws as discs), as prt render shows it. */
  updateShGrid(li, r, rot) {
    const key = `${li}|${r.join(",")}`;
    if (this.shGridKey === key) return;
    const gl = this.gl;
    const shown = rot.coeffs;
    gl.activeTexture(gl.TEXTURE5);
    gl.bindTexture(gl.TEXTURE_2D, this.shGridTex);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, GRID_WIDTH, GRID_HEIGHT + 2, gl.RGB, gl.FLOAT,
                     shGrid(shown));
    gl.activeTexture(gl.TEXTURE0);
    this.shGridKey = key;
  }

  /**
   * Draw one frame of `view`: {transport, lighting, rotation (9, row-major), exposure (stops),
   * tonemap, background: {kind, color}, camera: {origin, target, up, fov}}.
   */
  draw(view) {
    const gl = this.gl, h = this.header;
    const lt = h.lightings[view.lighting];
    const frame = lookAt(view.camera.origin, view.camera.target, view.camera.up);
    if (!frame) throw new ViewerError("the camera's up direction is parallel to its view direction");
    const t0 = performance.now();
    const rot = this.rotated(view.lighting, view.rotation);
    const t = h.transports[view.transport];
    const glossy = this.glossyLobe(view);
    const timer = this.timer;

    // the work of a lighting change: the radiance pass (Σ l·T per vertex; for the glossy
    // term also M·l per vertex), then the lights' shadow maps
    timer.begin("radiance");
    let ran = this.updateRadiance(view, rot);
    if (glossy) {
      if (!t.texel && this.copiedKey !== this.radianceKey) {
        this.pulled.copyRadiance(this.radianceBuf);
        this.copiedKey = this.radianceKey;
      }
      ran = this.glossy.update(view.transport, rot.coeffs, lt.bands,
                               `${view.lighting}|${view.rotation.join(",")}`) || ran;
    }
    timer.end(ran);
    if (ran) this.cpuMs = performance.now() - t0;   // the CPU's part of a lighting change
    if (this.syncPasses) this.passMs.radiance = (this.finish(), performance.now() - t0);
    const shadowed = t.lights.shadowed;
    timer.begin("shadows");
    const drawnShadows = this.shadows.key;
    const lights = !lt.lights.length ? null
      : shadowed ? this.shadows.render(view.lighting, view.rotation, this.vao, this.indexCount)
        : this.shadows.frames(view.lighting, view.rotation);
    timer.end(this.shadows.key !== drawnShadows);
    const t1 = performance.now();
    if (this.syncPasses) this.passMs.shadows = (this.finish(), performance.now() - t1);

    timer.begin("surface");
    const t2 = performance.now();
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, this.width, this.height);
    const transparent = view.background.kind === "transparent";
    gl.clearColor(0, 0, 0, transparent ? 0 : 1);
    gl.clearDepth(1);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    gl.disable(gl.CULL_FACE);         // a back is drawn: black, or its own transport's light
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);

    const [near, far] = depthRange(view.camera.origin, h.mesh.centre, h.mesh.radius);
    const exposure = Math.fround(Math.pow(2, view.exposure));
    const tonemap = TONEMAPS[view.tonemap] ?? 0;

    // surface
    const s = this.surfaceProgram(Boolean(lights), glossy ? glossy.bands : 0,
                                  Boolean(t.back) && !glossy, Boolean(t.texel)), u = s.u;
    gl.useProgram(s.program);
    const local = { ...frame, origin: sub(frame.origin, this.frameOrigin) };
    gl.uniformMatrix4fv(u.u_viewProj, false,
                        viewProjection(local, view.camera.fov, this.width, this.height, near, far));
    gl.uniform1f(u.u_exposure, exposure);
    gl.uniform1i(u.u_tonemap, tonemap);
    gl.uniform1i(u.u_nLights, lights ? lights.dirs.length : 0);
    if (lights) {
      gl.uniform1i(u.u_shadowed, shadowed ? 1 : 0);
      const n = lights.dirs.length;
      gl.uniform3fv(u.u_lightDir, lights.dirs.flat());
      gl.uniform3fv(u.u_lightRadiance, lt.lights.flatMap((l) => l.radiance));
      const alpha = lt.lights.map((l) => 2 * Math.asin(Math.sqrt(Math.min(1, l.solid_angle / (4 * Math.PI)))));
      gl.uniform1fv(u.u_lightSin2, alpha.map((a) => Math.sin(a) ** 2));
      gl.uniform1fv(u.u_lightTan, alpha.map((a) => Math.tan(Math.min(a, 1.5))));
      const mats = new Float32Array(16 * n);
      lights.tex.forEach((m, i) => mats.set(m, 16 * i));
      gl.uniformMatrix4fv(u.u_lightMatrix, false, mats);
      gl.uniform1f(u.u_shadowSpan, lights.span);
      gl.uniform1f(u.u_shadowTexels, this.shadows.texels);
    }
    if (glossy) {
      gl.uniform3fv(u.u_eye, local.origin);
      gl.uniform3fv(u.u_specular, glossy.specular);
      gl.uniform1f(u.u_exponent, glossy.exponent);
      gl.uniform1fv(u.u_rho, Float32Array.from(lobeWeights(glossy.exponent, glossy.bands)));
    }
    if (glossy || t.texel) {
      // pulled geometry: the corners read by gl_VertexID (the glossy pass binds its own)
      const corners = glossy ? this.glossy.bind(s, view.transport) : this.pulled.bind(s);
      if (t.texel) this.bindTexel(s, t);
      gl.bindVertexArray(this.emptyVao);
      gl.drawArrays(gl.TRIANGLES, 0, corners);
    } else {
      gl.bindVertexArray(this.vao);
      gl.drawElements(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_INT, 0);
    }

    // background: only where the surface left the far plane
    let kind = BACKGROUNDS[view.background.kind] ?? 0;
    if (kind === 1 && !(h.env || lt.env)) kind = 0;
    if (kind >= 0) {
      if (kind === 1) {
        gl.activeTexture(gl.TEXTURE4);
        gl.bindTexture(gl.TEXTURE_2D, this.envTexOf[view.lighting]);
        gl.activeTexture(gl.TEXTURE0);
      }
      if (kind === 2) this.updateShGrid(view.lighting, view.rotation, rot);
      const b = this.backgrounds[kind], bu = b.u;
      gl.useProgram(b.program);
      gl.depthFunc(gl.LEQUAL);
      gl.depthMask(false);
      gl.uniform3fv(bu.u_color, view.background.color);
      gl.uniform3fv(bu.u_forward, frame.forward);
      gl.uniform3fv(bu.u_right, frame.right);
      gl.uniform3fv(bu.u_up, frame.up);
      const tn = Math.tan(view.camera.fov * Math.PI / 360);
      gl.uniform2f(bu.u_tan, tn, tn * this.height / this.width);
      gl.uniform2f(bu.u_size, this.width, this.height);
      // GL matrices are column-major: pass R's columns
      const r = view.rotation;
      gl.uniformMatrix3fv(bu.u_rotation, false, [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]);
      gl.uniform1f(bu.u_exposure, exposure);
      gl.uniform1i(bu.u_tonemap, tonemap);
      if (kind === 2) {
        // the lights split off the map, drawn as their discs over the SH of the rest
        const dirs = lights ? lights.dirs : [];      // the shadow maps' rotated directions
        gl.uniform1i(bu.u_nDiscs, dirs.length);
        if (dirs.length) {
          gl.uniform3fv(bu.u_discDir, dirs.flat());
          gl.uniform3fv(bu.u_discRadiance, lt.lights.flatMap((l) => l.radiance));
          gl.uniform1fv(bu.u_discCos, lt.lights.map((l) => 1 - l.solid_angle / (2 * Math.PI)));
        }
      }
      gl.bindVertexArray(this.emptyVao);
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      gl.depthMask(true);
    }
    gl.bindVertexArray(null);
    timer.end();
    if (this.syncPasses) this.passMs.surface = (this.finish(), performance.now() - t2);
    this.frames += 1;
  }

  /** The glossy lobe drawn with `view` ({bands, specular, exponent}), or null: the transport
   *  is not glossy or its glossy part is switched off. The view's specular colour and exponent,
   *  where it has them, else the transport's own (prt render's defaults, resolved by prt). */
  glossyLobe(view) {
    const e = this.header.transports[view.transport].glossy;
    if (!e || !view.glossy) return null;
    return { bands: e.bands, specular: view.specular || e.specular,
             exponent: view.exponent ?? e.exponent };
  }

  /** GPU bytes of the textures transport `ti` needs (its transport, direct part and glossy
   *  part, and the glossy surface's geometry). */
  textureBytes(ti) {
    const t = this.header.transports[ti];
    const size = (L) => (L ? L.width * L.height * L.layers * 16 : 0);
    const side = (x) => (x ? size(x.layout) + size(x.direct && x.direct.layout) +
      size(x.lights_indirect && x.lights_indirect.layout) : 0);
    const texel = t.texel && this.rows ? this.rows.bytes + this.atlas(t).bytes +
      (t.glossy ? 0 : this.pulled.bytes()) : 0;
    return side(t) + side(t.back) + texel +
      (this.glossy && t.glossy ? this.glossy.bytes(ti) : 0);
  }

  /** Wait for the frame to be done (SwiftShader ignores gl.finish: a 1-pixel read does not).
   *  Synchronous: for benchmarks (browsers log a performance warning about the stall). */
  finish() {
    const gl = this.gl, px = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    return px;
  }

  /** The canvas as RGBA bytes, rows top to bottom, read without stalling: into a pixel-pack
   *  buffer behind a fence, fetched once the fence has signalled (call right after draw). */
  async pixels() {
    const gl = this.gl, w = this.width, hgt = this.height, n = w * hgt * 4;
    const buf = gl.createBuffer();
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, buf);
    gl.bufferData(gl.PIXEL_PACK_BUFFER, n, gl.STREAM_READ);
    gl.readPixels(0, 0, w, hgt, gl.RGBA, gl.UNSIGNED_BYTE, 0);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
    await this.done();
    const px = new Uint8Array(n);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, buf);
    gl.getBufferSubData(gl.PIXEL_PACK_BUFFER, 0, px);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
    gl.deleteBuffer(buf);
    const out = new Uint8Array(n), row = w * 4;
    for (let y = 0; y < hgt; y++) out.set(px.subarray((hgt - 1 - y) * row, (hgt - y) * row), y * row);
    return out;
  }

  /** Resolves once every command issued so far has completed (a fence, polled). */
  done() {
    const gl = this.gl;
    const sync = gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0);
    gl.flush();
    return new Promise((resolve) => {
      const poll = () => {
        const r = gl.clientWaitSync(sync, 0, 0);
        if (r === gl.ALREADY_SIGNALED || r === gl.CONDITION_SATISFIED || r === gl.WAIT_FAILED) {
          gl.deleteSync(sync);
          resolve();
        } else {
          setTimeout(poll, 1);
        }
      };
      poll();
    });
  }
}
