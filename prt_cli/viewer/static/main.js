// Start-up of the viewer page: read the data file and the shaders, draw the first frame — the
// frame `prt render` draws with the same command line — then redraw on demand.
//
// For scripts and tests: window.prtReady = true once the first frame is on the canvas;
// window.prtError = a readable message when the page cannot draw (also shown on the page);
// window.prtView = the page's API (state, setters, capture, benchmarks); window.prtSH = the
// SH rotation module (for comparing it with prt_cli.rotation).

import { loadScene, DataError } from "./data.js";
import { OrbitCamera } from "./camera.js";
import { Renderer, ViewerError } from "./renderer.js";
import { Controls, DEG_PER_PIXEL } from "./ui.js";
import * as sh from "./shrotation.js";
import { MAX_EXPONENT, WELL_REPRESENTED, energyBeyond, transferTable } from "./glossy.js";

window.prtReady = false;
window.prtError = null;
window.prtSH = sh;

const SHADERS = ["common.glsl", "radiance.vert", "radiance.frag", "surface.vert", "surface.frag",
                 "background.vert", "background.frag", "shadow.vert", "shadow.frag", "planar.glsl",
                 "pass.vert", "transfer.frag", "sh.glsl", "transfer_vertex.glsl", "atlas.glsl"];

function showError(message) {
  window.prtError = message;
  const box = document.getElementById("error");
  box.textContent = message;
  box.hidden = false;
  document.getElementById("loading").hidden = true;
  document.body.classList.add("failed");
}

async function fetchText(name) {
  let r;
  try {
    r = await fetch(name, { cache: "no-cache" });
  } catch (err) {
    if (location.protocol === "file:") {
      throw new DataError(`${name}: cannot be read from a page opened as a file; serve this ` +
        "folder over HTTP (prt view … --serve, or any static web server)");
    }
    throw new DataError(`${name}: cannot be fetched (${err.message})`);
  }
  if (!r.ok) throw new DataError(`${name}: not found (HTTP ${r.status}): the viewer folder is incomplete`);
  return r.text();
}

/** The glossy part of the status line: the transfer's form, the lobe, and what it costs. */
function glossyText(t, lobe) {
  const e = t.glossy;
  const form = e.form === "cpca"
    ? `CPCA ${e.clusters} clusters × ${e.components}` +
      (e.error !== null ? ` (error ${(100 * e.error).toFixed(2)} %)` : "")
    : "raw transfer";
  if (!lobe) return `glossy ${form}: glossy part off (diffuse part shown)`;
  const beyond = energyBeyond(lobe.exponent, e.bands);
  return `glossy ${form}, exponent ${+lobe.exponent.toPrecision(6)}` +
    (beyond > WELL_REPRESENTED ? ` (too sharp for ${e.bands} bands: ` +
      `${(100 * beyond).toFixed(0)} % of the lobe's energy beyond them, blurred)` : "");
}

/** A specular colour ks: [r, g, b] (or one grey value), each in [0, 1]. */
function checkSpecular(v) {
  const rgb = typeof v === "number" ? [v, v, v] : Array.from(v, Number);
  if (rgb.length !== 3 || rgb.some((x) => !(x >= 0 && x <= 1))) {
    throw new RangeError("specular must be R,G,B (or one grey value), each in [0, 1]");
  }
  return rgb;
}

/** A Phong exponent in (0, 10⁴]. */
function checkExponent(v) {
  const s = Number(v);
  if (!(s > 0 && s <= MAX_EXPONENT)) throw new RangeError(`exponent must be > 0 and ≤ ${MAX_EXPONENT}`);
  return s;
}

function toBase64(bytes) {
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) {
    s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  }
  return btoa(s);
}

const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : 0.5 * (s[s.length / 2 - 1] + s[s.length / 2]);
};

async function main() {
  const canvas = document.getElementById("canvas");
  const loading = document.getElementById("loading");
  const t0 = performance.now();
  const [scene, sources] = await Promise.all([
    loadScene("scene.prtv", (f) => { loading.textContent = `loading ${Math.round(100 * f)} %`; }),
    Promise.all(SHADERS.map(fetchText)).then((texts) => Object.fromEntries(SHADERS.map((n, i) => [n, texts[i]]))),
  ]);
  const tLoad = performance.now() - t0;
  const h = scene.header;
  canvas.width = h.view.width;
  canvas.height = h.view.height;
  canvas.style.width = `${h.view.width}px`;
  canvas.style.height = `${h.view.height}px`;
  const gl = canvas.getContext("webgl2", { antialias: false, alpha: true, depth: true,
                                           preserveDrawingBuffer: false, powerPreference: "high-performance" });
  if (!gl) {
    throw new ViewerError("this browser has no WebGL2 (or it is switched off); the viewer needs it");
  }
  if (gl.drawingBufferWidth !== h.view.width || gl.drawingBufferHeight !== h.view.height) {
    throw new ViewerError(`this browser gives the canvas ${gl.drawingBufferWidth}×` +
      `${gl.drawingBufferHeight} pixels, not ${h.view.width}×${h.view.height}; write the ` +
      "viewer with a smaller --width/--height");
  }
  canvas.addEventListener("webglcontextlost", (e) => {
    e.preventDefault();
    showError("the browser took the WebGL context away (a GPU reset or too little memory); " +
      "reload the page");
  });
  const t1 = performance.now();
  const renderer = new Renderer(gl, scene, sources);
  const cam0 = h.view.camera;
  const camera = new OrbitCamera(cam0.origin, cam0.target, cam0.up, cam0.fov, h.mesh.radius);
  const view = {
    transport: h.view.transport, lighting: h.view.lighting,
    rotation: h.view.rotation.flat(), exposure: h.view.exposure, tonemap: h.view.tonemap,
    background: { kind: h.view.background.kind, color: h.view.background.color },
    camera,
    // the glossy lobe: null = each glossy transport's own (its entry's); glossy: shown or not
    specular: h.view.specular, exponent: h.view.exponent, glossy: h.view.glossy !== false,
  };
  view.home = { rotation: view.rotation.slice() };

  let pending = false;
  let last = 0;
  const draw = () => {
    renderer.draw(view);
  };
  const controls = new Controls(document.getElementById("panel"), canvas, h, view, camera,
                                { specular: checkSpecular, exponent: checkExponent }, () => {
    if (pending) return;
    pending = true;
    requestAnimationFrame((now) => {
      pending = false;
      try {
        draw();
      } catch (err) {
        showError(err.message);
        return;
      }
      const dt = last ? now - last : 0;
      last = now;
      pollTimes(dt);
    });
  });
  const status = (dt) => {
    const t = h.transports[view.transport], ms = renderer.timer.ms;
    const f = (x) => (x === undefined ? "…" : x.toFixed(x < 10 ? 2 : 1));
    const lobe = renderer.glossyLobe(view);
    const mb = (b) => `${(b / 2 ** 20).toFixed(b < 2 ** 24 ? 1 : 0)} MB`;
    return `${h.mesh.vertices.toLocaleString("en")} vertices, ${h.mesh.faces.toLocaleString("en")} ` +
      `triangles · ${t.bands} bands${t.per_channel ? " RGB" : ""}` +
      (t.texel ? ` · per texel: ${t.texel.size}×${t.texel.size} atlas, ` +
        `${t.texel.rows.toLocaleString("en")} rows` : "") +
      (t.back ? " · two-sided (the backs have their own transport)" : "") +
      (t.glossy ? ` · ${glossyText(t, lobe)}` : "") +
      (dt ? ` · ${dt.toFixed(1)} ms between frames` : "") +
      ` · light change: CPU ${f(renderer.cpuMs)} ms (SH rotation ${f(renderer.rotationMs || 0)}` +
      (lobe ? `, glossy table ${f(renderer.glossy.cpuMs)}` : "") + `), radiance pass ` +
      `${f(ms.radiance)} ms` + (h.lightings[view.lighting].lights.length ? `, shadow maps ${f(ms.shadows)} ms` : "") +
      ` · surface pass ${f(ms.surface)} ms (${renderer.timer.method})` +
      ` · transport textures ${mb(renderer.textureBytes(view.transport))}` +
      (t.shown !== "all" ? ` · shows the ${t.shown} of this ${t.kind} transport` : "") +
      (h.lightings[view.lighting].lights.length && t.lights.note ? ` · ${t.lights.note}` : "") +
      (h.lightings[view.lighting].lights.length && t.lights_indirect
        ? ` · the lights' bounce light at ${t.lights_indirect.bands} bands` : "");
  };
  // the passes' costs arrive a frame or more after it: refresh the status line when they do
  let polling = 0;
  const pollTimes = (dt) => {
    clearTimeout(polling);
    const tick = (left) => {
      const done = renderer.timer.poll();
      controls.showStatus(status(dt));
      if (!done && left > 0) polling = setTimeout(() => tick(left - 1), 20);
    };
    tick(100);
  };

  draw();
  await renderer.done();
  await new Promise((resolve) => requestAnimationFrame(resolve));   // presented
  const tFirst = performance.now() - t1;
  loading.hidden = true;
  pollTimes(0);

  window.prtView = {
    header: h,
    timings: { loadMs: tLoad, firstFrameMs: tFirst, bytes: scene.bytes },
    degreesPerPixel: DEG_PER_PIXEL,
    /** The view as prt render's options would state it. */
    state() {
      const e = sh.matrixToEuler(view.rotation);
      const lobe = renderer.glossyLobe({ ...view, glossy: true });
      return {
        transport: view.transport, lighting: view.lighting, exposure: view.exposure,
        tonemap: view.tonemap, background: { ...view.background },
        rotation: view.rotation.slice(), euler: e, rotate: e.map((x) => x.toPrecision(12)).join(","),
        camera: { origin: camera.origin.slice(), target: camera.target.slice(), up: camera.up.slice(), fov: camera.fov },
        // the glossy lobe in effect (the transport's own where the view sets none)
        glossy: view.glossy, specular: lobe ? lobe.specular.slice() : null,
        exponent: lobe ? lobe.exponent : null,
      };
    },
    set(changes) {
      for (const [k, v] of Object.entries(changes)) {
        if (k === "euler") view.rotation = sh.eulerToMatrix(...v);
        else if (k === "rotation") view.rotation = v.slice();
        else if (k === "background") view.background = { ...view.background, ...v };
        else if (k === "specular") view.specular = v === null ? null : checkSpecular(v);
        else if (k === "exponent") view.exponent = v === null ? null : checkExponent(v);
        else if (k in view) view[k] = v;
        else throw new Error(`unknown view setting ${k}`);
      }
      controls.sync();
      draw();
      return this.state();
    },
    /** The radiance pass's result for the view shown (drawn now): base64 float32, drawn
     *  vertices × RGBA (albedo · Σ l·T, or Σ l·T with a texture; for tests). */
    async vertexRadiance() {
      draw();
      await renderer.done();
      const out = new Float32Array(renderer.drawn * 4);
      gl.bindBuffer(gl.COPY_READ_BUFFER, renderer.radianceBuf);
      gl.getBufferSubData(gl.COPY_READ_BUFFER, 0, out);
      gl.bindBuffer(gl.COPY_READ_BUFFER, null);
      return toBase64(new Uint8Array(out.buffer));
    },
    /** The transferred radiance M_p·l of every vertex of the glossy transport shown (drawn
     *  now): {layout, data: base64 float32 of the lit texture's layers} (for tests). */
    async glossyLit() {
      draw();
      const lit = await renderer.glossy.readLit(view.transport, () => renderer.done());
      return { layout: lit.layout, data: toBase64(new Uint8Array(lit.data.buffer)) };
    },
    /** Draw now and return the canvas as base64 RGBA bytes, rows top to bottom. */
    async capture() {
      draw();
      return toBase64(await renderer.pixels());
    },
    /** Median milliseconds of `n` frames, each forced to completion by a 1-pixel read, and of
     *  their parts (each part waited for: radiance pass with the CPU's share of a lighting
     *  change, shadow maps, surface pass with the background; `cpuMs` that CPU share: SH
     *  rotation, glossy table, issuing the passes). mode "camera": the camera orbits; "light":
     *  the lighting turns (SH rotation each frame). */
    benchmark(n = 20, mode = "camera") {
      const times = [], rot = [], parts = { radiance: [], shadows: [], surface: [] }, cpu = [];
      const table = [];
      const saved = view.rotation.slice();
      draw();
      renderer.finish();
      renderer.syncPasses = true;
      try {
        for (let i = 0; i < n; i++) {
          const t = performance.now();
          renderer.cpuMs = 0;
          if (renderer.glossy) renderer.glossy.cpuMs = 0;
          if (mode === "light") view.rotation = sh.matMul(sh.axisRotation(1, 1), view.rotation);
          else camera.orbit(0.5, 0);
          draw();
          renderer.finish();
          times.push(performance.now() - t);
          rot.push(mode === "light" ? renderer.rotationMs || 0 : 0);
          for (const k of Object.keys(parts)) parts[k].push(renderer.passMs[k] || 0);
          cpu.push(renderer.cpuMs || 0);
          table.push(renderer.glossy ? renderer.glossy.cpuMs : 0);
        }
      } finally {
        renderer.syncPasses = false;
        view.rotation = saved;
      }
      return { frameMs: median(times), rotationMs: median(rot), frames: times,
               radianceMs: median(parts.radiance), shadowsMs: median(parts.shadows),
               surfaceMs: median(parts.surface), cpuMs: median(cpu), tableMs: median(table),
               textureBytes: renderer.textureBytes(view.transport) };
    },
    /** Median milliseconds, for the CPCA transport shown, of lighting its K·(N + 1) cluster
     *  vectors on the CPU in JavaScript (float64) — Sloan et al.'s split, which the page
     *  leaves to the GPU's transfer pass: for the benchmark's comparison. */
    cpcaCpuCost(n = 5) {
      const t = h.transports[view.transport], e = t.glossy;
      if (!e || e.form !== "cpca") throw new Error("not a CPCA transport");
      const rows = scene.arrays[e.rows.array], L = e.rows.layout, w = e.vis_coeffs;
      const count = e.clusters * (e.components + 1), n2 = e.bands * e.bands;
      const vectors = new Float64Array(count * w);      // out of the planar layout
      for (let p = 0; p < L.planes; p++) {
        for (let i = 0; i < count; i++) {
          for (let c = 0; c < 4 && 4 * p + c < w; c++) {
            vectors[i * w + 4 * p + c] = rows[((p * L.slices) * L.height * 2048 + i) * 4 + c];
          }
        }
      }
      const table = transferTable(scene.arrays[e.gaunt.index], scene.arrays[e.gaunt.value],
                                  h.lightings[view.lighting].coeffs.flat(), e.bands,
                                  h.lightings[view.lighting].bands, w);
      const out = new Float64Array(count * n2 * 3), times = [];
      for (let k = 0; k < n; k++) {
        const t0 = performance.now();
        out.fill(0);
        for (let i = 0; i < count; i++) {
          for (let j = 0; j < w; j++) {
            const v = vectors[i * w + j];
            if (v === 0) continue;
            const a = j * n2 * 3, o = i * n2 * 3;
            for (let q = 0; q < n2 * 3; q++) out[o + q] += v * table[a + q];
          }
        }
        times.push(performance.now() - t0);
      }
      return median(times);
    },
    /** Median milliseconds of one exact SH rotation of lighting `i` (all its bands). */
    rotationCost(n = 50, i = 0) {
      const c = h.lightings[i].coeffs.flat();
      const times = [];
      for (let k = 0; k < n; k++) {
        const r = sh.eulerToMatrix(k * 7.3, k * 3.1, k * 1.7);
        const t = performance.now();
        sh.rotateCoeffs(c, r, 3);
        times.push(performance.now() - t);
      }
      return median(times);
    },
  };
  window.prtReady = true;
}

window.addEventListener("error", (e) => showError(`internal error: ${e.message}`));
window.addEventListener("unhandledrejection", (e) => showError(`internal error: ${e.reason && e.reason.message || e.reason}`));
main().catch((err) => {
  showError(err instanceof DataError || err instanceof ViewerError ? err.message
    : `internal error: ${err && err.message || err}`);
});
