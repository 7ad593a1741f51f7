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

window.prtReady = false;
window.prtError = null;
window.prtSH = sh;

const SHADERS = ["common.glsl", "radiance.vert", "radiance.frag", "surface.vert", "surface.frag", "background.vert", "background.frag",
                 "shadow.vert", "shadow.frag"];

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
  };
  view.home = { rotation: view.rotation.slice() };

  let pending = false;
  let last = 0;
  const draw = () => {
    renderer.draw(view);
  };
  const controls = new Controls(document.getElementById("panel"), canvas, h, view, camera, () => {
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
      controls.showStatus(status(dt));
    });
  });
  const status = (dt) => {
    const t = h.transports[view.transport];
    return `${h.mesh.vertices.toLocaleString("en")} vertices, ${h.mesh.faces.toLocaleString("en")} ` +
      `triangles · ${t.bands} bands${t.per_channel ? " RGB" : ""}` +
      (dt ? ` · ${dt.toFixed(1)} ms between frames` : "") +
      ` · light rotation ${(renderer.rotationMs || 0).toFixed(2)} ms` +
      (t.shown !== "all" ? ` · shows the ${t.shown} of this ${t.kind} transport` : "") +
      (h.lightings[view.lighting].lights.length && t.lights.note ? ` · ${t.lights.note}` : "");
  };

  draw();
  await renderer.done();
  await new Promise((resolve) => requestAnimationFrame(resolve));   // presented
  const tFirst = performance.now() - t1;
  loading.hidden = true;
  controls.showStatus(status(0));

  window.prtView = {
    header: h,
    timings: { loadMs: tLoad, firstFrameMs: tFirst, bytes: scene.bytes },
    degreesPerPixel: DEG_PER_PIXEL,
    /** The view as prt render's options would state it. */
    state() {
      const e = sh.matrixToEuler(view.rotation);
      return {
        transport: view.transport, lighting: view.lighting, exposure: view.exposure,
        tonemap: view.tonemap, background: { ...view.background },
        rotation: view.rotation.slice(), euler: e, rotate: e.map((x) => x.toPrecision(12)).join(","),
        camera: { origin: camera.origin.slice(), target: camera.target.slice(), up: camera.up.slice(), fov: camera.fov },
      };
    },
    set(changes) {
      for (const [k, v] of Object.entries(changes)) {
        if (k === "euler") view.rotation = sh.eulerToMatrix(...v);
        else if (k === "rotation") view.rotation = v.slice();
        else if (k === "background") view.background = { ...view.background, ...v };
        else if (k in view) view[k] = v;
        else throw new Error(`unknown view setting ${k}`);
      }
      controls.sync();
      draw();
      return this.state();
    },
    /** Draw now and return the canvas as base64 RGBA bytes, rows top to bottom. */
    async capture() {
      draw();
      return toBase64(await renderer.pixels());
    },
    /** Median milliseconds of `n` frames, each forced to completion by a 1-pixel read.
     *  mode "camera": the camera orbits; "light": the lighting turns (SH rotation each frame). */
    benchmark(n = 20, mode = "camera") {
      const times = [], rot = [];
      const saved = view.rotation.slice();
      draw();
      renderer.finish();
      for (let i = 0; i < n; i++) {
        const t = performance.now();
        if (mode === "light") view.rotation = sh.matMul(sh.axisRotation(1, 1), view.rotation);
        else camera.orbit(0.5, 0);
        draw();
        renderer.finish();
        times.push(performance.now() - t);
        rot.push(renderer.rotationMs || 0);
      }
      view.rotation = saved;
      return { frameMs: median(times), rotationMs: median(rot), frames: times };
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
