// Validates GLB files with the Khronos glTF-Validator (npm package `gltf-validator`).
// usage: node .ci/validate_gltf.cjs NODE_MODULES_DIR FILE.glb...
// Prints each file's counts and every message; exits 1 if any file has an error or a warning.
const fs = require("fs");
const path = require("path");
const [modules, ...files] = process.argv.slice(2);
const validator = require(path.join(modules, "gltf-validator"));
(async () => {
  let failed = false;
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      maxIssues: 100,
    });
    const i = report.issues;
    console.log(
      `${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints` +
        ` (validator ${report.validatorVersion})`,
    );
    for (const m of i.messages) {
      console.log(`  [${["error", "warning", "info", "hint"][m.severity]}] ${m.code} ${m.pointer || ""}: ${m.message}`);
    }
    if (i.numErrors > 0 || i.numWarnings > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
})();
