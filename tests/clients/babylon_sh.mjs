// Babylon.js (npm `@babylonjs/core`, pinned in package.json) reading prt's Babylon export.
// usage: node babylon_sh.mjs EXPORT.json QUERY.json [FACES.f32 SIZE] RESULT.json
//   The export's `irradiance` goes through Babylon's own .env reader (UploadEnvSpherical) into
//   a SphericalPolynomial; its preScaledHarmonics — what the PBR material uploads by default
//   (useSphericalHarmonics) — are evaluated at QUERY.json's normals with the formula of
//   Babylon's shader include harmonicsFunctions (the SPHERICAL_HARMONICS branch, its own text).
//   `polynomial` evaluates the polynomial itself (the shader's other branch) for comparison.
//   With FACES.f32 (six float32 RGB faces posx … negz, SIZE² each, rows top first), Babylon's
//   CubeMapToSphericalPolynomialTools computes its own polynomial from the same cube map.
import { readFileSync, writeFileSync } from 'node:fs';
import { SphericalHarmonics, SphericalPolynomial } from '@babylonjs/core/Maths/sphericalPolynomial.js';
import { UploadEnvSpherical } from '@babylonjs/core/Misc/environmentTextureTools.js';
import { CubeMapToSphericalPolynomialTools } from '@babylonjs/core/Misc/HighDynamicRange/cubemapToSphericalPolynomial.js';
import { harmonicsFunctions } from '@babylonjs/core/Shaders/ShadersInclude/harmonicsFunctions.js';

const args = process.argv.slice(2);
const resultPath = args.pop();
const [exportPath, queryPath, facesPath, sizeText] = args;
const doc = JSON.parse(readFileSync(exportPath, 'utf8'));
const query = JSON.parse(readFileSync(queryPath, 'utf8'));

const texture = {};
UploadEnvSpherical(texture, { version: 2, irradiance: doc.irradiance });
const poly = texture._sphericalPolynomial;
const pre = poly.preScaledHarmonics;

// The SPHERICAL_HARMONICS branch of computeEnvironmentIrradiance, from Babylon's shader text.
const src = harmonicsFunctions.shader;
const start = src.indexOf('vec3 computeEnvironmentIrradiance(vec3 normal) {return ');
const expr = src.slice(start, src.indexOf(';}', start))
  .replace('vec3 computeEnvironmentIrradiance(vec3 normal) {return ', '');
const names = ['L00', 'L1_1', 'L10', 'L11', 'L2_2', 'L2_1', 'L20', 'L21', 'L22'];
const js = expr.replace(/vSpherical(L\d_?\d)/g, (_, n) => `u.${n}`).replace(/normal\./g, 'n.');
const shIrradiance = new Function('u', 'n', `return ${js};`);
const members = { L00: 'l00', L1_1: 'l1_1', L10: 'l10', L11: 'l11', L2_2: 'l2_2', L2_1: 'l2_1',
  L20: 'l20', L21: 'l21', L22: 'l22' };
const evalSH = ([x, y, z]) => [0, 1, 2].map((c) => {
  const u = {};
  for (const k of names) u[k] = [pre[members[k]].x, pre[members[k]].y, pre[members[k]].z][c];
  return shIrradiance(u, { x, y, z });
});
const evalPoly = (p, [x, y, z]) => ['x', 'y', 'z'].map((c) =>
  p.x[c] * x + p.y[c] * y + p.z[c] * z + p.xx[c] * x * x + p.yy[c] * y * y + p.zz[c] * z * z
  + p.xy[c] * x * y + p.yz[c] * y * z + p.zx[c] * z * x);

const result = {
  irradiance: query.normals.map(evalSH),
  polynomial: query.normals.map((n) => evalPoly(poly, n)),
  shaderExpression: expr,
  fromHarmonics: null, cubePolynomial: null,
};
// Babylon's own SphericalPolynomial.FromHarmonics of the harmonics prt wrote.
const fh = SphericalPolynomial.FromHarmonics(SphericalHarmonics.FromArray(doc.harmonics));
result.fromHarmonics = Object.fromEntries(['x', 'y', 'z', 'xx', 'yy', 'zz', 'yz', 'zx', 'xy']
  .map((k) => [k, [fh[k].x, fh[k].y, fh[k].z]]));
if (facesPath) {
  const size = Number(sizeText);
  const all = new Float32Array(readFileSync(facesPath).buffer.slice(0));
  const n = size * size * 3;
  const face = (i) => all.subarray(i * n, (i + 1) * n);
  const cube = { size, right: face(0), left: face(1), up: face(2), down: face(3), front: face(4),
    back: face(5), format: 4, type: 1, gammaSpace: false };
  const p = CubeMapToSphericalPolynomialTools.ConvertCubeMapToSphericalPolynomial(cube);
  result.cubePolynomial = Object.fromEntries(['x', 'y', 'z', 'xx', 'yy', 'zz', 'yz', 'zx', 'xy']
    .map((k) => [k, [p[k].x, p[k].y, p[k].z]]));
  result.cubeIrradiance = query.normals.map((nrm) => {
    const s = p.preScaledHarmonics;
    const [x, y, z] = nrm;
    return ['x', 'y', 'z'].map((c) => s.l00[c] + s.l1_1[c] * y + s.l10[c] * z + s.l11[c] * x
      + s.l2_2[c] * y * x + s.l2_1[c] * y * z + s.l20[c] * (3 * z * z - 1) + s.l21[c] * z * x
      + s.l22[c] * (x * x - y * y));
  });
}
writeFileSync(resultPath, JSON.stringify(result));
