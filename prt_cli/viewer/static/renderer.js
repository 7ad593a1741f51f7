// WebGL2: the scene's buffers and textures, the shadow maps of the split-off lights, and one
// frame = (radiance pass and shadow passes, when the lighting or its rotation changed) →
// surface → background, all in raw WebGL2.
//
// The radiance pass (radiance.vert) computes every drawn vertex's exit radiance Σ l·T into a
// buffer by transform feedback; the surface pass reads it as an attribute. Orbiting the
// camera redraws the surface only; turning the light re-runs the radiance pass (one vertex
// shader invocation per vertex, not per triangle corner) and the shadow maps.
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
// bilinear in the shader) and 6 the direct part T⁰ of the transport shown. Units that a scene
// does not use hold a 1×1 placeholder of the right type, so no draw ever samples an
// incomplete texture. The rotated lighting reaches the radiance pass in a uniform buffer
// (binding 0).

import { lookAt, viewProjection, depthRange, cross, normalize, dot } from "./camera.js";
import { apply, rotateCoeffs } from "./shrotation.js";
import { shGrid, GRID_WIDTH, GRID_HEIGHT } from "./shgrid.js";

export class ViewerError extends Error {}

const ATTR = { position: 0, normal: 1, albedo: 2, uv: 3, vid: 4, radiance: 5 };
const TONEMAPS = { clamp: 0, reinhard: 1, aces: 2 };
const BACKGROUNDS = { color: 0, env: 1, sh: 2, transparent: -1 };
/** Shadow-map side: 2048 texels for one or two lights, 1024 for more (memory). */
const shadowSize = (lights) => (lights <= 2 ? 2048 : 1024);

function compile(gl, type, source, name) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new ViewerError(`${name} does not compile: ${gl.getShaderInfoLog(s)}`);
  }
  return s;
}

function program(gl, vs, fs, names, feedback) {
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

const HEADER = "#version 300 es\nprecision highp float;\nprecision highp int;\n";
/** Taps of the shadow filter (surface.frag). */
const SEARCH_TAPS = 24, PCF_TAPS = 32;

/** GLSL constants: `n` points of a Fibonacci spiral in the unit disc, area-uniform or, with
 *  `radial`, uniform in radius (then also their radii). */
function discConstants(name, n, radial) {
  const pts = [], radii = [];
  for (let i = 0; i < n; i++) {
    const t = (i + 0.5) / n, r = radial ? t : Math.sqrt(t), a = i * 2.39996323;
    pts.push(`vec2(${(r * Math.cos(a)).toFixed(8)}, ${(r * Math.sin(a)).toFixed(8)})`);
    radii.push(r.toFixed(8));
  }
  let out = `const vec2 ${name}_DISC[${n}] = vec2[${n}](${pts.join(", ")});\n`;
  if (radial) out += `const float ${name}_RADIUS[${n}] = float[${n}](${radii.join(", ")});\n`;
  return out;
}

const SHADOW_TAPS = `#define SEARCH_TAPS ${SEARCH_TAPS}\n#define PCF_TAPS ${PCF_TAPS}\n` +
  discConstants("SEARCH", SEARCH_TAPS, true) + discConstants("PCF", PCF_TAPS, false);

/** vec4s of the radiance pass's `Lighting` block (radiance.vert): u_light then u_lightsSH. */
const LIGHTING_VEC4 = 2 * 192;

/** The `Lighting` block's data: coefficients i < `count` of channel c at vec4 c·64 + ⌊i/4⌋ —
 *  of l (+ l_L when `lightsSH` is given, the bounce light through T − T⁰) in u_light, and of
 *  l_L in u_lightsSH. Sums in float64, then float32: prt render's float32(l + l_L). */
function lightingBlock(rotated, lightsSH, count) {
  const out = new Float32Array(LIGHTING_VEC4 * 4);
  for (let i = 0; i < count; i++) {
    for (let c = 0; c < 3; c++) {
      const at = (c * 64 + (i >> 2)) * 4 + (i & 3), extra = lightsSH ? lightsSH[i * 3 + c] : 0;
      out[at] = rotated[i * 3 + c] + extra;
      out[192 * 4 + at] = extra;
    }
  }
  return out;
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
    this.radiance = program(gl, HEADER + sources["radiance.vert"], HEADER + sources["radiance.frag"],
                            ["radiance.vert", "radiance.frag"], ["v_radiance"]);
    const block = gl.getUniformBlockIndex(this.radiance.program, "Lighting");
    if (block === gl.INVALID_INDEX) throw new ViewerError("radiance.vert has no Lighting block");
    gl.uniformBlockBinding(this.radiance.program, block, 0);
    this.lightingBuf = gl.createBuffer();
    gl.bindBuffer(gl.UNIFORM_BUFFER, this.lightingBuf);
    gl.bufferData(gl.UNIFORM_BUFFER, LIGHTING_VEC4 * 16, gl.DYNAMIC_DRAW);
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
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
    this.lightKey = null;
    this.shadowKey = null;
    this.frames = 0;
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
      for (const L of [t.layout, t.direct && t.direct.layout].filter(Boolean)) {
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
    this.radianceBuf = buffer(this.drawn * 12, gl.DYNAMIC_COPY);
    // the surface pass
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    attrib(position, "position", 3);
    attrib(normal, "normal", 3);
    if (albedo) attrib(albedo, "albedo", 3);
    if (uv) attrib(uv, "uv", 2);
    attrib(this.radianceBuf, "radiance", 3);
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
    // shadow maps (units 2 and 3): one depth layer per light, at least a 1×1 placeholder
    const most = Math.max(0, ...h.lightings.map((l) => l.lights.length));
    this.shadowTexels = most ? shadowSize(most) : 1;
    this.shadowTex = gl.createTexture();
    gl.activeTexture(gl.TEXTURE2);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.shadowTex);
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.DEPTH_COMPONENT32F, this.shadowTexels,
                    this.shadowTexels, Math.max(1, most));
    gl.activeTexture(gl.TEXTURE3);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.shadowTex);
    this.compareSampler = gl.createSampler();
    gl.samplerParameteri(this.compareSampler, gl.TEXTURE_COMPARE_MODE, gl.COMPARE_REF_TO_TEXTURE);
    gl.samplerParameteri(this.compareSampler, gl.TEXTURE_COMPARE_FUNC, gl.LEQUAL);
    for (const s of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) {
      gl.samplerParameteri(this.compareSampler, s, gl.LINEAR);
    }
    this.rawSampler = gl.createSampler();
    for (const s of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) {
      gl.samplerParameteri(this.rawSampler, s, gl.NEAREST);
    }
    for (const sampler of [this.compareSampler, this.rawSampler]) {
      gl.samplerParameteri(sampler, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
      gl.samplerParameteri(sampler, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    }
    gl.bindSampler(2, this.compareSampler);
    gl.bindSampler(3, this.rawSampler);
    this.shadowFbo = [];
    for (let k = 0; k < most; k++) {
      const fbo = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
      gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, this.shadowTex, 0, k);
      gl.drawBuffers([gl.NONE]);
      gl.readBuffer(gl.NONE);
      if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) {
        throw new ViewerError("this browser cannot render shadow maps (depth texture arrays)");
      }
      this.shadowFbo.push(fbo);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    // the direct part T⁰ (unit 6): a placeholder until a transport that has one is shown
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
    gl.uniform1i(this.radiance.u.u_direct, 6);
    gl.useProgram(this.backgrounds[1].program);
    gl.uniform1i(this.backgrounds[1].u.u_map, 4);
    gl.useProgram(this.backgrounds[2].program);
    gl.uniform1i(this.backgrounds[2].u.u_map, 5);
  }

  /** The surface program for this scene's texturing, with or without split-off lights
   *  (compiled when first needed: each variant interpolates only what it uses). */
  surfaceProgram(lights) {
    const key = lights ? 1 : 0;
    if (!this.surfaces.has(key)) {
      const gl = this.gl, src = this.sources;
      const defs = `#define TEXTURED ${this.header.texture ? 1 : 0}\n#define LIGHTS ${key}\n`;
      const p = program(gl, HEADER + defs + src["surface.vert"],
                        HEADER + defs + src["common.glsl"] + "\n" + SHADOW_TAPS + src["surface.frag"],
                        ["surface.vert", `surface.frag (${defs.trim().replace(/\n/g, ", ")})`]);
      gl.useProgram(p.program);
      gl.uniform1i(p.u.u_albedoTex, 1);
      gl.uniform1i(p.u.u_shadow, 2);
      gl.uniform1i(p.u.u_shadowDepth, 3);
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

  /** Exit radiance of every drawn vertex for transport `view.transport` and the rotated
   *  lighting `rot` (:meth:`rotated`), by transform feedback into the radiance buffer (when
   *  they changed). */
  updateRadiance(view, rot) {
    const key = `${view.transport}|${view.lighting}|${view.rotation.join(",")}`;
    if (this.radianceKey === key) return;
    const gl = this.gl, h = this.header;
    const t = h.transports[view.transport], lt = h.lightings[view.lighting];
    const r = this.radiance, u = r.u;
    gl.useProgram(r.program);
    this.texelArray(t.array, t.layout, 0);
    const bounce = Boolean(t.lights.bounce && t.direct && rot.lightsSH);
    if (bounce) {
      this.texelArray(t.direct.array, t.direct.layout, 6);
      gl.uniform1i(u.u_directStride, t.direct.layout.stride);
      gl.uniform1i(u.u_directPerRow, t.direct.layout.per_row);
      gl.uniform1i(u.u_directRowsPerLayer, t.direct.layout.height);
    }
    gl.uniform1i(u.u_bounce, bounce ? 1 : 0);
    const k = Math.min(lt.bands, t.bands) ** 2;
    gl.bindBuffer(gl.UNIFORM_BUFFER, this.lightingBuf);
    gl.bufferSubData(gl.UNIFORM_BUFFER, 0, lightingBlock(rot.coeffs, bounce ? rot.lightsSH : null, k));
    gl.bindBuffer(gl.UNIFORM_BUFFER, null);
    gl.bindBufferBase(gl.UNIFORM_BUFFER, 0, this.lightingBuf);
    gl.uniform1i(u.u_stride, t.layout.stride);
    gl.uniform1i(u.u_perRow, t.layout.per_row);
    gl.uniform1i(u.u_rowsPerLayer, t.layout.height);
    gl.uniform1i(u.u_channelTexels, Math.ceil(t.coeffs / 4));
    gl.uniform1i(u.u_texels, Math.ceil(k / 4));
    gl.uniform1i(u.u_perChannel, t.per_channel ? 1 : 0);
    gl.uniform1i(u.u_split, h.mesh.split ? 1 : 0);
    gl.uniform1i(u.u_textured, h.texture ? 1 : 0);
    gl.bindVertexArray(this.radianceVao);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, this.feedback);
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, this.radianceBuf);
    gl.enable(gl.RASTERIZER_DISCARD);
    gl.beginTransformFeedback(gl.POINTS);
    gl.drawArrays(gl.POINTS, 0, this.drawn);
    gl.endTransformFeedback();
    gl.disable(gl.RASTERIZER_DISCARD);
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, null);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, null);
    gl.bindVertexArray(null);
    this.radianceKey = key;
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

  /** The orthographic frame of a light along `d` over the bounding sphere. */
  lightFrame(d) {
    const m = this.header.mesh, c = m.centre, rs = 1.02 * m.radius;
    const helper = Math.abs(d[1]) < 0.9 ? [0, 1, 0] : [1, 0, 0];
    const right = normalize(cross(helper, d)), up = cross(d, right);
    // clip x = right·(p − c)/rs, y = up·(p − c)/rs, z = (rs − d·(p − c))/rs − 1 ∈ [−1, 1]
    const rows = [
      [...right.map((v) => v / rs), -dot(right, c) / rs],
      [...up.map((v) => v / rs), -dot(up, c) / rs],
      [...d.map((v) => -v / rs), dot(d, c) / rs],
      [0, 0, 0, 1],
    ];
    const clip = new Float32Array(16), tex = new Float32Array(16);
    for (let i = 0; i < 4; i++) {
      for (let j = 0; j < 4; j++) {
        clip[j * 4 + i] = rows[i][j];
        // texture (u, v, depth) = clip · ½ + ½
        tex[j * 4 + i] = i < 3 ? 0.5 * rows[i][j] + (j === 3 ? 0.5 : 0) : rows[i][j];
      }
    }
    return { clip, tex, span: 2 * rs };
  }

  /** The lights of lighting `li` rotated by `r`: their directions and shadow-map frames. */
  lightFrames(li, r) {
    const key = `${li}|${r.join(",")}`;
    if (this.lightKey !== key) {
      const state = { dirs: [], tex: [], clip: [], span: 0 };
      for (const light of this.header.lightings[li].lights) {
        const d = normalize(apply(r, light.direction));
        const f = this.lightFrame(d);
        state.dirs.push(d);
        state.tex.push(f.tex);
        state.clip.push(f.clip);
        state.span = f.span;
      }
      this.lightKey = key;
      this.lightState = state;
    }
    return this.lightState;
  }

  /** Render the depth of each light of lighting `li` rotated by `r` into its layer (only
   *  when a shadowed transport is shown: an unshadowed bake's lights cast no shadow). */
  renderShadows(li, r) {
    const gl = this.gl, state = this.lightFrames(li, r);
    const key = `${li}|${r.join(",")}`;
    if (this.shadowKey === key) return state;
    gl.useProgram(this.shadow.program);
    gl.bindVertexArray(this.vao);
    gl.viewport(0, 0, this.shadowTexels, this.shadowTexels);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    gl.enable(gl.POLYGON_OFFSET_FILL);
    gl.polygonOffset(2.0, 2.0);
    state.clip.forEach((clip, k) => {
      gl.bindFramebuffer(gl.FRAMEBUFFER, this.shadowFbo[k]);
      gl.clear(gl.DEPTH_BUFFER_BIT);
      gl.uniformMatrix4fv(this.shadow.u.u_lightClip, false, clip);
      gl.drawElements(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_INT, 0);
    });
    gl.disable(gl.POLYGON_OFFSET_FILL);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.shadowKey = key;
    return state;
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
    const rot = this.rotated(view.lighting, view.rotation);
    const shadowed = h.transports[view.transport].lights.shadowed;
    const lights = !lt.lights.length ? null
      : shadowed ? this.renderShadows(view.lighting, view.rotation)
        : this.lightFrames(view.lighting, view.rotation);

    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, this.width, this.height);
    const transparent = view.background.kind === "transparent";
    gl.clearColor(0, 0, 0, transparent ? 0 : 1);
    gl.clearDepth(1);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    gl.disable(gl.CULL_FACE);         // prt render shades both sides of every triangle
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);

    const [near, far] = depthRange(view.camera.origin, h.mesh.centre, h.mesh.radius);
    const exposure = Math.fround(Math.pow(2, view.exposure));
    const tonemap = TONEMAPS[view.tonemap] ?? 0;

    // surface
    this.updateRadiance(view, rot);
    const s = this.surfaceProgram(Boolean(lights)), u = s.u;
    gl.useProgram(s.program);
    gl.uniformMatrix4fv(u.u_viewProj, false,
                        viewProjection(frame, view.camera.fov, this.width, this.height, near, far));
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
      gl.uniform1f(u.u_shadowTexels, this.shadowTexels);
    }
    gl.bindVertexArray(this.vao);
    gl.drawElements(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_INT, 0);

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
        const dirs = lt.lights.map((l) => normalize(apply(view.rotation, l.direction)));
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
    this.frames += 1;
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
