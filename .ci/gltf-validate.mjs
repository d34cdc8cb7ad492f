// Validates glTF/GLB files with the Khronos glTF-Validator and prints one JSON summary:
// {"files":[{"file","errors","warnings","infos","hints","messages":[first 20 errors/warnings]}]}.
// Usage: node .ci/gltf-validate.mjs FILE...   (exit 1 when any file has errors; 2 on bad usage)
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node .ci/gltf-validate.mjs FILE...");
  process.exit(2);
}
const out = [];
let failed = false;
for (const file of files) {
  try {
    const data = new Uint8Array(await readFile(file));
    const dir = path.dirname(file);
    const report = await validator.validateBytes(data, {
      uri: path.basename(file),
      maxIssues: 0,
      externalResourceFunction: async (uri) =>
        new Uint8Array(await readFile(path.join(dir, decodeURIComponent(uri)))),
    });
    const i = report.issues;
    const messages = i.messages
      .filter((m) => m.severity <= 1)
      .slice(0, 20)
      .map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer, message: m.message }));
    out.push({ file, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, hints: i.numHints, messages });
    if (i.numErrors > 0) failed = true;
  } catch (e) {
    out.push({ file, errors: 1, warnings: 0, infos: 0, hints: 0, messages: [{ code: "VALIDATOR_FAILED", severity: 0, message: String(e) }] });
    failed = true;
  }
}
console.log(JSON.stringify({ validator: "gltf-validator", files: out }));
process.exit(failed ? 1 : 0);
