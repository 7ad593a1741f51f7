// The pinhole camera of prt render (conventions §6; prt_cli/render/camera.py) and the orbit.
//
// look_at(origin, target, up): f = normalize(target − origin), right = normalize(f × up),
// image up = right × f; the field of view is horizontal; square pixels. A pixel centre
// (i + ½, j + ½) of a W×H image looks along f + x·t·right + y·t·(H/W)·up with t = tan(fov/2),
// x = 2(i + ½)/W − 1, y = 1 − 2(j + ½)/H — which is what the projection below rasterises, so
// the GPU's pixel centres see exactly prt render's primary rays.

import { apply, axisAngleRotation } from "./shrotation.js";

const rotate = (axis, degrees, v) => apply(axisAngleRotation(axis, degrees), v);

export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                                a[0] * b[1] - a[1] * b[0]];
export const length = (a) => Math.hypot(a[0], a[1], a[2]);
export const normalize = (a) => scale(a, 1 / length(a));

/** The camera frame of look_at; null when up is parallel to the view direction. */
export function lookAt(origin, target, up) {
  const f = sub(target, origin);
  const fl = length(f);
  if (!(fl > 0)) return null;
  const fn = scale(f, 1 / fl);
  const r = cross(fn, up);
  const rl = length(r);
  if (!(rl > 1e-9 * Math.max(1, length(up)))) return null;
  const rn = scale(r, 1 / rl);
  return { origin: origin.slice(), forward: fn, right: rn, up: cross(rn, fn) };
}

/**
 * Column-major 4×4 view-projection of a camera frame: view space x = right, y = image up,
 * −z = forward; perspective with horizontal fov `fovDeg`, aspect W/H, depth range [near, far].
 */
export function viewProjection(frame, fovDeg, width, height, near, far) {
  const t = Math.tan(fovDeg * Math.PI / 360);
  const sx = 1 / t, sy = width / (height * t);
  const { origin: o, right: r, up: u, forward: f } = frame;
  const a = (far + near) / (near - far), b = (2 * far * near) / (near - far);
  // rows of P·V (V rows: r, u, −f with translations)
  const rows = [
    [sx * r[0], sx * r[1], sx * r[2], -sx * dot(r, o)],
    [sy * u[0], sy * u[1], sy * u[2], -sy * dot(u, o)],
    [-a * f[0], -a * f[1], -a * f[2], a * dot(f, o) + b],
    [f[0], f[1], f[2], -dot(f, o)],
  ];
  const m = new Float32Array(16);
  for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) m[j * 4 + i] = rows[i][j];
  return m;
}

/**
 * Near and far planes that hold the whole bounding sphere (centre `c`, radius `r`) seen
 * from `origin`, with a near plane no closer than 1e-5 of the far one (depth precision).
 */
export function depthRange(origin, c, r) {
  const d = length(sub(c, origin));
  const far = d + 1.02 * r;
  return [Math.max(far * 1e-5, d - 1.02 * r), far];
}

/**
 * The orbit camera: a point `target` it turns about, an `origin`, the world `up` it keeps and
 * the horizontal `fov`. Orbit turns about `up` and the camera's right axis; zoom moves along
 * the view direction; pan moves origin and target together in the image plane.
 */
export class OrbitCamera {
  constructor(origin, target, up, fov, radius) {
    this.home = { origin: origin.slice(), target: target.slice() };
    this.origin = origin.slice();
    this.target = target.slice();
    this.up = normalize(up);
    this.fov = fov;
    this.radius = radius;
  }

  reset() {
    this.origin = this.home.origin.slice();
    this.target = this.home.target.slice();
  }

  frame() { return lookAt(this.origin, this.target, this.up); }

  /** Turn by `yaw` degrees about up and `pitch` degrees about the right axis. */
  orbit(yaw, pitch) {
    const off = sub(this.origin, this.target);
    const dist = length(off);
    let dir = scale(off, 1 / dist);
    dir = rotate(this.up, yaw, dir);
    // keep 1° away from the poles so that up and the view direction stay apart
    const angle = Math.acos(Math.max(-1, Math.min(1, dot(dir, this.up)))) * 180 / Math.PI;
    const p = Math.max(1 - angle, Math.min(179 - angle, -pitch));
    const right = cross(dir, this.up);
    if (length(right) > 1e-9) dir = rotate(normalize(right), -p, dir);
    this.origin = add(this.target, scale(normalize(dir), dist));
  }

  /** Move towards the target by the factor `factor` (< 1 closer). */
  zoom(factor) {
    const off = sub(this.origin, this.target);
    const dist = length(off);
    const next = Math.max(1e-3 * this.radius, Math.min(1e3 * this.radius, dist * factor));
    this.origin = add(this.target, scale(off, next / dist));
  }

  /** Move by (dx, dy) canvas pixels of a `width`-pixel-wide canvas at the target's depth. */
  pan(dx, dy, width) {
    const f = this.frame();
    if (!f) return;
    const dist = length(sub(this.origin, this.target));
    const perPixel = 2 * dist * Math.tan(this.fov * Math.PI / 360) / width;
    const move = add(scale(f.right, -dx * perPixel), scale(f.up, dy * perPixel));
    this.origin = add(this.origin, move);
    this.target = add(this.target, move);
  }
}
