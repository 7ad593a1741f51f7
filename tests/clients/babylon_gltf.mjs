// Babylon.js's own glTF loader (@babylonjs/loaders, its EXT_lights_image_based extension) on
// prt's GLB, in a NullEngine: only the GPU side is stubbed (a NullEngine can neither make a raw
// cube texture nor upload RGBD images), so everything the loader computes from the file runs.
// usage: node babylon_gltf.mjs FILE.glb QUERY.json RESULT.json
//   RESULT.json: the environment texture's name, mip and face counts, lodGenerationScale, and
//   its SphericalPolynomial's preScaledHarmonics evaluated (as Babylon's PBR shader does) at
//   QUERY.json's normals (in Babylon's frame).
import { readFileSync, writeFileSync } from 'node:fs';
import { NullEngine } from '@babylonjs/core/Engines/nullEngine.js';
import { Scene } from '@babylonjs/core/scene.js';
import { AppendSceneAsync } from '@babylonjs/core/Loading/sceneLoader.js';
import { RawCubeTexture } from '@babylonjs/core/Materials/Textures/rawCubeTexture.js';
import { InternalTexture } from '@babylonjs/core/Materials/Textures/internalTexture.js';
import '@babylonjs/loaders/glTF/2.0/index.js';

const [glbPath, queryPath, resultPath] = process.argv.slice(2);
const query = JSON.parse(readFileSync(queryPath, 'utf8'));
RawCubeTexture.prototype.updateRGBDAsync = function (data, sp, lodScale) {
  this._captured = { sp, mips: data.length, faces: data.map((m) => m.length), lodScale,
    bytes: data.map((m) => m.map((f) => f.byteLength)) };
  return Promise.resolve(this);
};
const engine = new NullEngine();
engine.createRawCubeTexture = function (data, size) {
  const t = new InternalTexture(this, 0);
  t.isCube = true; t.width = t.height = size; t.isReady = true;
  return t;
};
const scene = new Scene(engine);
const b64 = readFileSync(glbPath).toString('base64');
try {
  await AppendSceneAsync('data:model/gltf-binary;base64,' + b64, scene, { pluginExtension: '.glb' });
} catch (e) {
  console.error(String(e.innerError ? e.innerError.stack : e).slice(-2000));
  process.exit(1);
}
const t = scene.environmentTexture;
const c = t._captured;
const s = c.sp.preScaledHarmonics;
const at = ([x, y, z]) => ['x', 'y', 'z'].map((k) => s.l00[k] + s.l1_1[k] * y + s.l10[k] * z
  + s.l11[k] * x + s.l2_2[k] * y * x + s.l2_1[k] * y * z + s.l20[k] * (3 * z * z - 1)
  + s.l21[k] * z * x + s.l22[k] * (x * x - y * y));
writeFileSync(resultPath, JSON.stringify({ name: t.name, level: t.level, mips: c.mips,
  faces: c.faces, lodScale: c.lodScale, irradiance: query.normals.map(at) }));
