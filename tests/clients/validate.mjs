// Khronos glTF-Validator on one .glb: prints its report as JSON on stdout.
// usage: node validate.mjs FILE.glb
import { readFile } from 'node:fs/promises';
import validator from 'gltf-validator';

const path = process.argv[2];
const bytes = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(bytes, { maxIssues: 200, writeTimestamp: false });
process.stdout.write(JSON.stringify(report));
