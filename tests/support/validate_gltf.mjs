// Validates glTF / GLB files with the Khronos glTF-Validator (npm `gltf-validator`) and prints
// one JSON array on stdout: each file's full report (`issues.numErrors`, `numWarnings`,
// `numInfos`, `numHints`, `messages`), with `uri` the path given.
//
//   node tests/support/validate_gltf.mjs VALIDATOR_DIR FILE.glb [FILE.glb ...]
//
// VALIDATOR_DIR is the folder npm installed into (`npm install --prefix DIR gltf-validator`,
// as .ci/run does with DIR = target/gltf-validator); the package is loaded from its
// node_modules, so nothing is installed globally. Exit status 2: bad arguments or a validator
// that cannot be loaded; 3: a file the validator could not read at all.
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";
import path from "node:path";

const [dir, ...files] = process.argv.slice(2);
if (!dir || files.length === 0) {
  console.error("usage: validate_gltf.mjs VALIDATOR_DIR FILE.glb [FILE.glb ...]");
  process.exit(2);
}
let validator;
try {
  validator = createRequire(path.resolve(dir, "package.json"))("gltf-validator");
} catch (e) {
  console.error(`cannot load gltf-validator from ${dir}: ${e.message}\n` +
    `install it with: npm install --prefix ${dir} gltf-validator`);
  process.exit(2);
}
const reports = [];
for (const file of files) {
  try {
    const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
      uri: file,
      maxIssues: 1000,
    });
    reports.push(report);
  } catch (e) {
    console.error(`${file}: the validator could not read it: ${e}`);
    process.exit(3);
  }
}
console.log(JSON.stringify(reports, null, 1));
