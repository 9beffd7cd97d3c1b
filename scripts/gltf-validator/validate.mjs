// Validates glTF / .glb files with the Khronos glTF-Validator; prints one JSON line per file
// (errors, warnings, infos, the first messages) and exits 1 if any file has an error.
// Usage: node scripts/gltf-validator/validate.mjs FILE.glb...
import fs from 'node:fs';
import validator from 'gltf-validator';

let failed = false;
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(path)));
  const { numErrors, numWarnings, numInfos, messages } = report.issues;
  console.log(JSON.stringify({ path, errors: numErrors, warnings: numWarnings, infos: numInfos, messages: messages.slice(0, 10) }));
  failed ||= numErrors > 0;
}
process.exit(failed ? 1 : 0);
