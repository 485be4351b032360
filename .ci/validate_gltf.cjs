// Validates GLB files with the Khronos glTF-Validator (npm package `gltf-validator`).
// usage: node .ci/validate_gltf.cjs [--quiet] NODE_MODULES_DIR FILE.glb...
// Prints each file's counts and every message (with --quiet: only the files with an error or a
// warning, and a total); exits 1 if any file has an error or a warning.
const fs = require("fs");
const path = require("path");
const args = process.argv.slice(2);
const quiet = args[0] === "--quiet";
const [modules, ...files] = quiet ? args.slice(1) : args;
const validator = require(path.join(modules, "gltf-validator"));
(async () => {
  let failed = 0;
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      maxIssues: 100,
    });
    const i = report.issues;
    const bad = i.numErrors > 0 || i.numWarnings > 0;
    if (quiet && !bad) continue;
    console.log(
      `${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints` +
        ` (validator ${report.validatorVersion})`,
    );
    for (const m of i.messages) {
      console.log(`  [${["error", "warning", "info", "hint"][m.severity]}] ${m.code} ${m.pointer || ""}: ${m.message}`);
    }
    if (bad) failed += 1;
  }
  if (quiet) console.log(`${files.length} files validated, ${failed} with errors or warnings`);
  process.exit(failed > 0 ? 1 : 0);
})();
