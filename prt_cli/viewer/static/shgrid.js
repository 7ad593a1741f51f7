// The SH reconstruction Σ l_i Y_i(ω) of a lighting tabulated for the background (the `sh`
// background of prt render), on a W×H grid in the SH basis's own angles: texel (i, j) at
// φ = 2π(i + ½)/W = atan2(y, x), θ = π(j + ½)/H from +z (conventions §2).
//
// Separable, so it costs H·n² + W·H·(2n − 1) products instead of W·H·n²: for each row the
// Legendre part A_m(θ) = Σ_l c_lm √2 K P_l^|m|(cos θ) (the recurrence of prt_cli/sh.py's
// _polynomial_legendre, times sin^m θ), then per texel a sum over m of A_m cos mφ and
// A_−m sin mφ. A 16-band lighting on 512×256 takes a few milliseconds.

export const GRID_WIDTH = 512;
export const GRID_HEIGHT = 256;

/** Float32Array of W·H RGB texels, rows of increasing θ; `coeffs` flat n² × 3 (RGB). */
export function shGrid(coeffs, width = GRID_WIDTH, height = GRID_HEIGHT) {
  const nc = coeffs.length / 3, n = Math.round(Math.sqrt(nc));
  const out = new Float32Array(width * height * 3);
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
  for (let j = 0; j < height; j++) {
    const theta = (Math.PI * (j + 0.5)) / height;
    const z = Math.cos(theta), st = Math.sin(theta);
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
        for (let c = 0; c < 3; c++) {
          ac[m * 3 + c] += y * coeffs[(base + m) * 3 + c];
          if (m > 0) as[m * 3 + c] += y * coeffs[(base - m) * 3 + c];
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
