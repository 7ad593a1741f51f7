// The SH reconstruction Σ l_i Y_i(ω) of a lighting tabulated for the `sh` background (prt
// render's), as a lat-long of conventions §3 — texel (i, j) looks along φ = 2π(i + ½)/W,
// θ = π(j + ½)/H (φ = atan2(x, −z), θ from +y) — with one extra row at each pole (θ = 0 and
// θ = π), so the lookup interpolates towards the pole's own value instead of clamping.
//
// The SH basis separates about its own polar axis +z (conventions §2), so the coefficients are
// first carried into the lat-long's frame, (x', y', z') = (−z, x, y) (pole +y on z', and the
// local azimuth is the lat-long φ; a reflection, rotated exactly like any other orthogonal
// matrix). Then each row costs n² products for its Legendre part
// A_m(θ) = Σ_l c'_lm √2 K P_l^|m|(cos θ) (prt_cli/sh.py's recurrence, times sin^m θ) and each
// texel 2n − 1 for Σ_m A_m cos mφ + A_−m sin mφ: H·n² + W·H·(2n − 1) instead of W·H·n².

import { rotateCoeffs } from "./shrotation.js";

export const GRID_WIDTH = 512;
export const GRID_HEIGHT = 256;
/** prt's lat-long frame change (prt_cli/envmap/latlong.py's _LATLONG_FRAME). */
const LATLONG_FRAME = [0, 0, -1, 1, 0, 0, 0, 1, 0];

/** Float32Array of W·(H + 2) RGB texels: the pole θ = 0, H rows, the pole θ = π.
 *  `coeffs` flat n² × 3 (RGB) in prt's world frame. */
export function shGrid(coeffs, width = GRID_WIDTH, height = GRID_HEIGHT) {
  const c = rotateCoeffs(coeffs, LATLONG_FRAME, 3);
  const nc = c.length / 3, n = Math.round(Math.sqrt(nc));
  const rows = height + 2;
  const out = new Float32Array(width * rows * 3);
  const cosm = new Float64Array(n * width), sinm = new Float64Array(n * width);
  for (let i = 0; i < width; i++) {
    const phi = (2 * Math.PI * (i + 0.5)) / width;
    for (let m = 0; m < n; m++) {
      cosm[m * width + i] = Math.cos(m * phi);
      sinm[m * width + i] = Math.sin(m * phi);
    }
  }
  const ac = new Float64Array(n * 3), as = new Float64Array(n * 3);
  const q = new Float64Array(n);
  for (let j = 0; j < rows; j++) {
    const theta = j === 0 ? 0 : j === rows - 1 ? Math.PI : (Math.PI * (j - 0.5)) / height;
    const z = Math.cos(theta), st = j === 0 || j === rows - 1 ? 0 : Math.sin(theta);
    ac.fill(0);
    as.fill(0);
    let diag = 1 / Math.sqrt(4 * Math.PI);   // K_0^0
    let spow = 1;                            // sin^m θ
    for (let m = 0; m < n; m++) {
      if (m > 0) {
        diag *= -Math.sqrt((2 * m + 1) / (2 * m));
        spow *= st;
      }
      q[m] = diag;
      if (m + 1 < n) q[m + 1] = Math.sqrt(2 * m + 3) * z * diag;
      for (let l = m + 2; l < n; l++) {
        const a = Math.sqrt((4 * l * l - 1) / (l * l - m * m));
        const b = Math.sqrt(((l - 1) * (l - 1) - m * m) / (4 * (l - 1) * (l - 1) - 1));
        q[l] = a * (z * q[l - 1] - b * q[l - 2]);
      }
      const f = m === 0 ? spow : Math.SQRT2 * spow;
      for (let l = m; l < n; l++) {
        const y = f * q[l], base = l * (l + 1);
        for (let k = 0; k < 3; k++) {
          ac[m * 3 + k] += y * c[(base + m) * 3 + k];
          if (m > 0) as[m * 3 + k] += y * c[(base - m) * 3 + k];
        }
      }
    }
    for (let i = 0; i < width; i++) {
      let r = ac[0], g = ac[1], b = ac[2];
      for (let m = 1; m < n; m++) {
        const cm = cosm[m * width + i], sm = sinm[m * width + i];
        r += ac[m * 3] * cm + as[m * 3] * sm;
        g += ac[m * 3 + 1] * cm + as[m * 3 + 1] * sm;
        b += ac[m * 3 + 2] * cm + as[m * 3 + 2] * sm;
      }
      const k = (j * width + i) * 3;
      out[k] = r;
      out[k + 1] = g;
      out[k + 2] = b;
    }
  }
  return out;
}
