// The shadow maps of the lights split off the map (conventions §7): one orthographic depth
// layer per light over the mesh's bounding sphere, re-rendered when the lighting or its
// rotation changes, read by surface.frag's soft-shadow filter (PCSS sized by the cap) through
// two samplers on one texture array: unit 2 with depth comparison (hardware 2×2 PCF), unit 3
// raw (the blocker search). The filter's taps are GLSL constants written here (SHADOW_TAPS).

import { cross, normalize, dot, sub } from "./camera.js";
import { ViewerError } from "./glutil.js";
import { apply } from "./shrotation.js";

/** Shadow-map side: 2048 texels for one or two lights, 1024 for more (memory). */
const shadowSize = (lights) => (lights <= 2 ? 2048 : 1024);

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

export const SHADOW_TAPS = `#define SEARCH_TAPS ${SEARCH_TAPS}\n#define PCF_TAPS ${PCF_TAPS}\n` +
  discConstants("SEARCH", SEARCH_TAPS, true) + discConstants("PCF", PCF_TAPS, false);

export class ShadowMaps {
  /** `header`: the data file's; `program`: shadow.vert + shadow.frag. */
  constructor(gl, header, program) {
    this.gl = gl;
    this.header = header;
    this.program = program;
    this.key = null;
    this.lightKey = null;
    const most = Math.max(0, ...header.lightings.map((l) => l.lights.length));
    this.texels = most ? shadowSize(most) : 1;
    this.tex = gl.createTexture();
    gl.activeTexture(gl.TEXTURE2);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex);
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.DEPTH_COMPONENT32F, this.texels,
                    this.texels, Math.max(1, most));
    gl.activeTexture(gl.TEXTURE3);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex);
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
    this.fbo = [];
    for (let k = 0; k < most; k++) {
      const fbo = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
      gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, this.tex, 0, k);
      gl.drawBuffers([gl.NONE]);
      gl.readBuffer(gl.NONE);
      if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) {
        throw new ViewerError("this browser cannot render shadow maps (depth texture arrays)");
      }
      this.fbo.push(fbo);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  /** The orthographic frame of a light along `d` over the bounding sphere. */
  frame(d) {
    // in the frame of the positions (relative to mesh.frame_origin), as the surface draws them
    const m = this.header.mesh, c = sub(m.centre, m.frame_origin), rs = 1.02 * m.radius;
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
  frames(li, r) {
    const key = `${li}|${r.join(",")}`;
    if (this.lightKey !== key) {
      const state = { dirs: [], tex: [], clip: [], span: 0 };
      for (const light of this.header.lightings[li].lights) {
        const d = normalize(apply(r, light.direction));
        const f = this.frame(d);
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
   *  when a shadowed transport is shown: an unshadowed bake's lights cast no shadow), drawing
   *  the surface's `vao` (`indexCount` indices). */
  render(li, r, vao, indexCount) {
    const gl = this.gl, state = this.frames(li, r);
    const key = `${li}|${r.join(",")}`;
    if (this.key === key) return state;
    gl.useProgram(this.program.program);
    gl.bindVertexArray(vao);
    gl.viewport(0, 0, this.texels, this.texels);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    gl.enable(gl.POLYGON_OFFSET_FILL);
    gl.polygonOffset(2.0, 2.0);
    state.clip.forEach((clip, k) => {
      gl.bindFramebuffer(gl.FRAMEBUFFER, this.fbo[k]);
      gl.clear(gl.DEPTH_BUFFER_BIT);
      gl.uniformMatrix4fv(this.program.u.u_lightClip, false, clip);
      gl.drawElements(gl.TRIANGLES, indexCount, gl.UNSIGNED_INT, 0);
    });
    gl.disable(gl.POLYGON_OFFSET_FILL);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.key = key;
    return state;
  }
}
