// The controls: menus (transport, lighting, background, tone map), the exposure slider, the
// light's Euler angles, a glossy transport's lobe (its glossy part on or off, the specular
// colour ks as --specular takes it, the exponent as --exponent), and the mouse on the canvas.
//
// Mouse: left drag orbits; Shift + left drag (or right drag) rotates the lighting — dragging
// right turns it about the camera's up axis (+0.5° per pixel, right-handed: a light in front
// of the camera moves to the right), dragging up turns it about the camera's right axis so a
// light in front moves up; Ctrl/⌘ + left drag (or middle drag) pans; the wheel zooms.

import { axisAngleRotation, eulerToMatrix, matMul, matrixToEuler, orthonormalize } from "./shrotation.js";

/** Degrees of light rotation per pixel of drag. */
export const DEG_PER_PIXEL = 0.5;
/** Degrees of orbit per pixel of drag. */
export const ORBIT_DEG_PER_PIXEL = 0.4;

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") e.textContent = v;
    else e.setAttribute(k, v);
  }
  e.append(...children);
  return e;
}

function select(id, label, options, value, onChange) {
  const s = el("select", { id });
  options.forEach(([val, text]) => s.append(el("option", { value: String(val), text })));
  s.value = String(value);
  s.addEventListener("change", () => onChange(s.value));
  return el("label", { for: id }, el("span", { text: label }), s);
}

const fmt = (x) => {
  const r = Math.round(x * 1000) / 1000;
  return String(Object.is(r, -0) ? 0 : r);
};

export class Controls {
  constructor(panel, canvas, header, view, camera, checks, redraw) {
    this.view = view;
    this.checks = checks;
    this.camera = camera;
    this.redraw = redraw;
    this.header = header;
    this.build(panel);
    this.bindMouse(canvas);
  }

  build(panel) {
    const h = this.header, v = this.view;
    const transports = h.transports.map((t, i) => [i, `${t.mode || t.kind} — ${t.name} (${t.bands} bands${t.per_channel ? ", RGB" : ""})`]);
    const lightings = h.lightings.map((l, i) => [i, `${l.name} (${l.bands} bands${l.lights.length ? `, ${l.lights.length} light${l.lights.length > 1 ? "s" : ""}` : ""})`]);
    const maps = h.env || h.lightings.some((l) => l.env);
    const backgrounds = [...(maps ? [["env", "environment map"]] : []), ["sh", "SH + lights"],
                         ["color", "colour"], ["transparent", "transparent"]];
    this.evInput = el("input", { id: "exposure", type: "range", min: String(v.exposure - 8),
                                 max: String(v.exposure + 8), step: "0.1", value: String(v.exposure) });
    this.evText = el("output", { for: "exposure", text: `${fmt(v.exposure)} EV` });
    this.evInput.addEventListener("input", () => {
      v.exposure = Number(this.evInput.value);
      this.evText.textContent = `${fmt(v.exposure)} EV`;
      this.redraw();
    });
    this.euler = ["x", "y", "z"].map((axis) => {
      const input = el("input", { id: `rot${axis}`, type: "number", step: "1", value: "0" });
      input.addEventListener("change", () => this.setEuler(this.euler.map((e) => Number(e.value) || 0)));
      return input;
    });
    this.glossyBox = el("input", { id: "glossy", type: "checkbox" });
    this.glossyBox.checked = v.glossy;
    this.glossyBox.addEventListener("change", () => { v.glossy = this.glossyBox.checked; this.redraw(); });
    this.specularInput = el("input", { id: "specular", type: "text", size: "12" });
    this.specularInput.addEventListener("change", () => this.setLobe("specular", this.specularInput.value
      .split(",").map((x) => Number(x.trim()))));
    this.exponentInput = el("input", { id: "exponent", type: "number", step: "1", min: "0" });
    this.exponentInput.addEventListener("change", () => this.setLobe("exponent", this.exponentInput.value));
    this.glossyPanel = el("fieldset", { id: "glossy-panel", class: "glossy" },
      el("legend", { text: "glossy lobe (Phong, about the mirror direction)" }),
      el("label", { for: "glossy" }, el("span", { text: "glossy part" }), this.glossyBox),
      el("label", { for: "specular" }, el("span", { text: "specular ks" }), this.specularInput),
      el("label", { for: "exponent" }, el("span", { text: "exponent s" }), this.exponentInput));
    const resetLight = el("button", { type: "button", id: "reset-light", text: "reset light" });
    resetLight.addEventListener("click", () => { v.rotation = v.home.rotation.slice(); this.sync(); this.redraw(); });
    const resetView = el("button", { type: "button", id: "reset-view", text: "reset view" });
    resetView.addEventListener("click", () => { this.camera.reset(); this.redraw(); });
    this.status = el("p", { id: "status" });
    panel.append(
      el("h1", { text: `prt view — ${h.mesh.name}` }),
      select("transport", "transport", transports, v.transport,
             (x) => { v.transport = Number(x); this.sync(); this.redraw(); }),
      select("lighting", "lighting", lightings, v.lighting, (x) => { v.lighting = Number(x); this.redraw(); }),
      select("background", "background", backgrounds, v.background.kind, (x) => { v.background.kind = x; this.redraw(); }),
      select("tonemap", "tone map", [["clamp", "clamp"], ["reinhard", "Reinhard"], ["aces", "ACES"]], v.tonemap,
             (x) => { v.tonemap = x; this.redraw(); }),
      el("label", { for: "exposure" }, el("span", { text: "exposure" }), this.evInput, this.evText),
      el("fieldset", {}, el("legend", { text: "light rotation (Euler °, x then y then z)" }),
         ...this.euler.map((e, i) => el("label", { for: e.id }, el("span", { text: "xyz"[i] }), e)), resetLight),
      this.glossyPanel,
      resetView,
      el("p", { class: "help", text: "drag: orbit · shift+drag or right-drag: rotate the light · " +
                                      "ctrl+drag or middle-drag: pan · wheel: zoom" }),
      this.status,
    );
    this.sync();
  }

  setEuler(angles) {
    this.view.rotation = eulerToMatrix(...angles);
    this.sync();
    this.redraw();
  }

  /** Set the lobe's `what` ("specular" or "exponent") from the inputs; a value the checks
   *  refuse is shown as the error tooltip and leaves the lobe as it was. */
  setLobe(what, value) {
    const input = what === "specular" ? this.specularInput : this.exponentInput;
    try {
      const x = this.checks[what](what === "specular" && value.length === 1 ? value[0] : value);
      this.view[what] = x;
      input.setCustomValidity("");
      input.title = "";
    } catch (err) {
      input.setCustomValidity(err.message);
      input.title = err.message;
    }
    this.sync();
    this.redraw();
  }

  /** Show the rotation's Euler angles in the inputs, and the lobe of a glossy transport. */
  sync() {
    const e = matrixToEuler(this.view.rotation);
    this.euler.forEach((input, i) => { input.value = fmt(e[i]); });
    const g = this.header.transports[this.view.transport].glossy;
    this.glossyPanel.hidden = !g;
    if (g) {
      const ks = this.view.specular || g.specular;
      this.glossyBox.checked = this.view.glossy;
      if (document.activeElement !== this.specularInput) {
        this.specularInput.value = ks.every((x) => x === ks[0]) ? fmt(ks[0]) : ks.map(fmt).join(",");
      }
      if (document.activeElement !== this.exponentInput) {
        this.exponentInput.value = String(+(this.view.exponent ?? g.exponent).toPrecision(6));
      }
    }
  }

  rotateLight(dx, dy) {
    const f = this.camera.frame();
    if (!f) return;
    let r = this.view.rotation;
    if (dx) r = matMul(axisAngleRotation(this.camera.up, dx * DEG_PER_PIXEL), r);
    if (dy) r = matMul(axisAngleRotation(f.right, dy * DEG_PER_PIXEL), r);
    this.view.rotation = orthonormalize(r);
    this.sync();
  }

  bindMouse(canvas) {
    let drag = null;
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
    canvas.addEventListener("pointerdown", (e) => {
      const mode = e.button === 2 || (e.button === 0 && e.shiftKey) ? "light"
        : e.button === 1 || (e.button === 0 && (e.ctrlKey || e.metaKey)) ? "pan"
          : e.button === 0 ? "orbit" : null;
      if (!mode) return;
      e.preventDefault();
      canvas.setPointerCapture(e.pointerId);
      drag = { mode, x: e.clientX, y: e.clientY, id: e.pointerId };
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag || e.pointerId !== drag.id) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      if (!dx && !dy) return;
      if (drag.mode === "light") this.rotateLight(dx, dy);
      else if (drag.mode === "orbit") this.camera.orbit(-dx * ORBIT_DEG_PER_PIXEL, -dy * ORBIT_DEG_PER_PIXEL);
      else this.camera.pan(dx, dy, canvas.clientWidth || canvas.width);
      this.redraw();
    });
    const end = (e) => {
      if (drag && e.pointerId === drag.id) drag = null;
    };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.camera.zoom(Math.exp(Math.max(-1, Math.min(1, e.deltaY / 500))));
      this.redraw();
    }, { passive: false });
  }

  showStatus(text) { this.status.textContent = text; }
}
