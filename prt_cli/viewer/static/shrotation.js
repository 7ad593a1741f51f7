// Rotations of the world frame and their exact action on real SH coefficients: a port of
// prt_cli/rotation.py (conventions §2, §4), so that the page rotates the lighting exactly as
// `prt render --rotate` does.
//
// Matrices are arrays of 9 numbers, row-major, acting on column vectors in prt's right-handed,
// +y-up frame. A rotation R applied to the lighting carries radiance from ω to Rω,
// L'(ω) = L(R⁻¹ω); its SH coefficients are c'_l = D_l(R) c_l per band l, with D_1 the matrix R
// seen in the basis (−y, z, −x) and the higher bands from the recurrence of Ivanic and
// Ruedenberg [1] with the corrections of [2] (rotation.py's _recurrence_tables and _band_block,
// entry by entry). Everything runs in float64.
//
// [1] J. Ivanic, K. Ruedenberg, "Rotation Matrices for Real Spherical Harmonics. Direct
//     Determination by Recursion", J. Phys. Chem. 100(15), 6342–6347, 1996.
// [2] J. Ivanic, K. Ruedenberg, "Additions and Corrections", J. Phys. Chem. A 102(45), 1998.

/** The most bands the page rotates and lays out: 32 (1,024 coefficients), the recurrence being
 *  exact and stable that far (tests/test_viewer_browser.py checks it against a direct
 *  evaluation at 17 to 32 bands). */
export const MAX_BANDS = 32;

// ------------------------------------------------------------------------------ 3×3 rotations

/** Right-handed rotation by `degrees` about world axis 0 (x), 1 (y) or 2 (z). */
export function axisRotation(axis, degrees) {
  const t = degrees * Math.PI / 180, c = Math.cos(t), s = Math.sin(t);
  const i = (axis + 1) % 3, j = (axis + 2) % 3;
  const r = identity();
  r[i * 3 + i] = c; r[i * 3 + j] = -s; r[j * 3 + i] = s; r[j * 3 + j] = c;
  return r;
}

export function identity() { return [1, 0, 0, 0, 1, 0, 0, 0, 1]; }

export function matMul(a, b) {
  const out = new Array(9);
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) {
      out[i * 3 + j] = a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j];
    }
  }
  return out;
}

export function transpose(a) {
  return [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]];
}

export function apply(a, v) {
  return [a[0] * v[0] + a[1] * v[1] + a[2] * v[2], a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
          a[6] * v[0] + a[7] * v[1] + a[8] * v[2]];
}

/** Euler degrees (rx, ry, rz), extrinsic x then y then z: R = Rz·Ry·Rx (`--rotate RX,RY,RZ`). */
export function eulerToMatrix(rx, ry, rz) {
  return matMul(axisRotation(2, rz), matMul(axisRotation(1, ry), axisRotation(0, rx)));
}

/** The Euler angles (degrees) of a rotation, R = Rz(rz)·Ry(ry)·Rx(rx), ry in [−90, 90]. */
export function matrixToEuler(r) {
  const deg = 180 / Math.PI;
  const sy = Math.max(-1, Math.min(1, -r[6]));
  const ry = Math.asin(sy);
  if (Math.abs(sy) < 1 - 1e-12) {
    return [Math.atan2(r[7], r[8]) * deg, ry * deg, Math.atan2(r[3], r[0]) * deg];
  }
  // Gimbal lock (ry = ±90°): only rz ∓ rx is defined; report rx = 0.
  return [0, ry * deg, Math.atan2(-r[1], r[4]) * deg];
}

/** Right-handed rotation by `degrees` about `axis` (any non-zero length; Rodrigues). */
export function axisAngleRotation(axis, degrees) {
  const n = Math.hypot(axis[0], axis[1], axis[2]);
  const [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
  const t = degrees * Math.PI / 180, c = Math.cos(t), s = Math.sin(t), k = 1 - c;
  return [c + x * x * k, x * y * k - z * s, x * z * k + y * s,
          y * x * k + z * s, c + y * y * k, y * z * k - x * s,
          z * x * k - y * s, z * y * k + x * s, c + z * z * k];
}

/** The nearest rotation by Gram–Schmidt on the rows (drags accumulate rounding). */
export function orthonormalize(r) {
  const a = [r[0], r[1], r[2]];
  let n = Math.hypot(...a); a[0] /= n; a[1] /= n; a[2] /= n;
  const b = [r[3], r[4], r[5]];
  const d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  b[0] -= d * a[0]; b[1] -= d * a[1]; b[2] -= d * a[2];
  n = Math.hypot(...b); b[0] /= n; b[1] /= n; b[2] /= n;
  const c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  return [...a, ...b, ...c];
}

function det3(r) {
  return r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6])
       + r[2] * (r[3] * r[7] - r[4] * r[6]);
}

// ------------------------------------------------------------------------------ SH rotation

// prt's band-1 functions are (Y1−1, Y10, Y11) = √(3/4π) (−y, z, −x): component order and sign.
const BAND1_COMPONENT = [1, 2, 0];
const BAND1_SIGN = [-1, 1, -1];

const tables = new Map();

/** Band-l constants of the recurrence ([1] eq. 8.1 with [2]'s table), as in rotation.py. */
function recurrenceTables(l) {
  if (tables.has(l)) return tables.get(l);
  const n = 2 * l + 1;
  const u = new Float64Array(n * n), v = new Float64Array(n * n), w = new Float64Array(n * n);
  const rows = [];
  for (let mi = 0; mi < n; mi++) {
    const m = mi - l, am = Math.abs(m), d = m === 0 ? 1 : 0;
    for (let ni = 0; ni < n; ni++) {
      const nn = ni - l;
      const denom = Math.abs(nn) < l ? (l + nn) * (l - nn) : 2 * l * (2 * l - 1);
      u[mi * n + ni] = Math.sqrt((l + m) * (l - m) / denom);
      v[mi * n + ni] = 0.5 * Math.sqrt((1 + d) * (l + am - 1) * (l + am) / denom) * (1 - 2 * d);
      w[mi * n + ni] = -0.5 * Math.sqrt(Math.max(0, (l - am - 1) * (l - am)) / denom) * (1 - d);
    }
    // V = α·P(+1, l, a⁺, n) + β·P(−1, l, a⁻, n); W = γ·P(+1, l, b⁺, n) + δ·P(−1, l, b⁻, n).
    const pos = m > 0, neg = m < 0;
    rows.push({
      vap: pos ? m - 1 : neg ? m + 1 : 1,
      vam: pos ? -m + 1 : neg ? -m - 1 : -1,
      alpha: pos ? (m === 1 ? Math.SQRT2 : 1) : (m === -1 ? 0 : 1),
      beta: pos ? (m === 1 ? 0 : -1) : (m === -1 ? Math.SQRT2 : 1),
      wap: pos ? m + 1 : neg ? m - 1 : 0,
      wam: pos ? -m - 1 : neg ? -m + 1 : 0,
      gamma: m === 0 ? 0 : 1,
      delta: pos ? 1 : neg ? -1 : 0,
    });
  }
  const t = { u, v, w, rows };
  tables.set(l, t);
  return t;
}

/** D_l from D_1 (`r1`, 3×3, index j+1 for j = −1, 0, 1) and D_{l−1} (`prev`). */
function bandBlock(l, r1, prev) {
  const n = 2 * l + 1, pn = 2 * l - 1;
  const { u, v, w, rows } = recurrenceTables(l);
  // D_{l−1}[a, b], zero for |a| ≥ l; R_ij = r1[i+1][j+1].
  const D = (a, b) => (Math.abs(a) < l ? prev[(a + l - 1) * pn + (b + l - 1)] : 0);
  const R = (i, j) => r1[(i + 1) * 3 + (j + 1)];
  // P(i, l, a, n) of [1].
  const P = (i, a, b) => {
    if (Math.abs(a) >= l) return 0;
    if (b === l) return R(i, 1) * D(a, l - 1) - R(i, -1) * D(a, -l + 1);
    if (b === -l) return R(i, 1) * D(a, -l + 1) + R(i, -1) * D(a, l - 1);
    return R(i, 0) * D(a, b);
  };
  const out = new Float64Array(n * n);
  for (let mi = 0; mi < n; mi++) {
    const m = mi - l, t = rows[mi];
    for (let ni = 0; ni < n; ni++) {
      const b = ni - l, k = mi * n + ni;
      let val = 0;
      if (u[k] !== 0) val += u[k] * P(0, m, b);
      if (v[k] !== 0) val += v[k] * (t.alpha * P(1, t.vap, b) + t.beta * P(-1, t.vam, b));
      if (w[k] !== 0) val += w[k] * (t.gamma * P(1, t.wap, b) + t.delta * P(-1, t.wam, b));
      out[k] = val;
    }
  }
  return out;
}

/**
 * Exact SH rotation blocks D_0 … D_{n−1} of the orthogonal matrix `r` (rotation.py's
 * sh_rotation_blocks): block l is a Float64Array of (2l+1)² entries, row-major, rows and
 * columns m = −l … l. Improper matrices (det −1) use D_l(R) = (−1)^l D_l(−R).
 */
export function shRotationBlocks(r, nBands) {
  if (!(nBands >= 0 && nBands <= MAX_BANDS && Number.isInteger(nBands))) {
    throw new RangeError(`bands must be a whole number from 0 to ${MAX_BANDS}, got ${nBands}`);
  }
  let m = r.slice();
  const reflect = det3(m) < 0;
  if (reflect) m = m.map((x) => -x);
  const blocks = [];
  if (nBands === 0) return blocks;
  blocks.push(Float64Array.of(1));
  if (nBands === 1) return blocks;
  const r1 = new Float64Array(9);
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) {
      r1[i * 3 + j] = BAND1_SIGN[i] * m[BAND1_COMPONENT[i] * 3 + BAND1_COMPONENT[j]] * BAND1_SIGN[j];
    }
  }
  blocks.push(r1);
  for (let l = 2; l < nBands; l++) blocks.push(bandBlock(l, r1, blocks[l - 1]));
  if (reflect) {
    for (let l = 1; l < nBands; l += 2) blocks[l] = blocks[l].map((x) => -x);
  }
  return blocks;
}

/**
 * Rotate coefficients: `coeffs` is a flat array of n² rows × `channels` (row i = coefficient
 * l(l+1)+m, channels interleaved, e.g. RGB lighting). Returns a Float64Array of the same
 * layout, c'_l = D_l c_l per band.
 */
export function rotateCoeffs(coeffs, r, channels = 3) {
  const nc = coeffs.length / channels;
  const nb = Math.round(Math.sqrt(nc));
  if (nb * nb !== nc) throw new RangeError(`${nc} coefficients is not a square number`);
  const blocks = shRotationBlocks(r, nb);
  const out = new Float64Array(coeffs.length);
  for (let l = 0; l < nb; l++) {
    const s = l * l, n = 2 * l + 1, d = blocks[l];
    for (let i = 0; i < n; i++) {
      for (let c = 0; c < channels; c++) {
        let acc = 0;
        for (let j = 0; j < n; j++) acc += d[i * n + j] * coeffs[(s + j) * channels + c];
        out[(s + i) * channels + c] = acc;
      }
    }
  }
  return out;
}
