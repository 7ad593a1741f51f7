// three.js (npm `three`, pinned in package.json) reading prt's LightProbe JSON.
// usage: node threejs_probe.mjs PROBE.json QUERY.json RESULT.json
//   QUERY.json: {"normals": [[x, y, z], …], "directions": [[x, y, z], …]}
//   RESULT.json: {"revision", "type", "intensity", "irradiance": [[r, g, b], …] (getIrradianceAt
//   of each normal, times the probe's intensity), "equirectUv": [[u, v], …] (three.js's own
//   equirectUv, taken from the shader chunk three ships, for each direction)}
import { readFileSync, writeFileSync } from 'node:fs';
import * as THREE from 'three';

const [probePath, queryPath, resultPath] = process.argv.slice(2);
const json = JSON.parse(readFileSync(probePath, 'utf8'));
const query = JSON.parse(readFileSync(queryPath, 'utf8'));

const object = new THREE.ObjectLoader().parse(json);
if (!object.isLightProbe) throw new Error(`ObjectLoader gave a ${object.type}, not a LightProbe`);
const target = new THREE.Vector3();
const irradiance = query.normals.map(([x, y, z]) => {
  object.sh.getIrradianceAt(new THREE.Vector3(x, y, z), target);
  return [target.x * object.intensity, target.y * object.intensity, target.z * object.intensity];
});

// three.js's equirectUv is GLSL in ShaderChunk.common; evaluate that very text: cut the function
// out of the chunk and turn its three statements into JavaScript.
const chunk = THREE.ShaderChunk.common;
const body = chunk.slice(chunk.indexOf('vec2 equirectUv('));
const code = body.slice(body.indexOf('{') + 1, body.indexOf('}'))
  .replace(/\/\/.*$/gm, '')
  .replace(/\bfloat\s+/g, 'const ')
  .replace(/\bvec2\s*\(/g, '[').replace(/return \[([^;]*)\);/, 'return [$1];')
  .replace(/\batan\s*\(/g, 'Math.atan2(').replace(/\basin\s*\(/g, 'Math.asin(')
  .replace(/\bclamp\s*\(/g, 'clamp(');
const equirectUv = new Function('dir', 'clamp', 'RECIPROCAL_PI', 'RECIPROCAL_PI2', code);
const clamp = (v, lo, hi) => Math.min(Math.max(v, lo), hi);
const uv = (query.directions || []).map(([x, y, z]) =>
  equirectUv({ x, y, z }, clamp, 1 / Math.PI, 0.5 / Math.PI));

writeFileSync(resultPath, JSON.stringify({ revision: THREE.REVISION, type: object.type,
  intensity: object.intensity, irradiance, equirectUv: uv, equirectUvSource: code }));
