// Validate a .glb/.gltf file with the Khronos glTF validator; prints its JSON report.
// Usage: node validate_gltf.mjs FILE
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const path = process.argv[2];
const data = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(data, { maxIssues: 100, uri: path });
process.stdout.write(JSON.stringify(report.issues));
