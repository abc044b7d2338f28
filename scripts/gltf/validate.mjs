// Runs the Khronos glTF-Validator on each file given and fails (exit 1) on any error or
// warning; degenerate triangles count as errors, since bubblemesh promises none.
// Usage: node scripts/gltf/validate.mjs FILE.glb|FILE.gltf...   (after `npm ci` in scripts/gltf)
// Prints one line per file: name, numbers of errors, warnings, infos and hints, then the
// first messages of each error or warning.
import { readFileSync } from "node:fs";
import { basename } from "node:path";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  let report;
  try {
    report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
      uri: basename(file),
      maxIssues: 1000,
      severityOverrides: { ACCESSOR_INDEX_TRIANGLE_DEGENERATE: 0 },
      externalResourceFunction: () => Promise.reject("external resources are not expected"),
    });
  } catch (e) {
    console.log(`${file}: validator refused the file: ${e}`);
    failed = true;
    continue;
  }
  const i = report.issues;
  console.log(
    `${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints` +
      ` (${report.info?.totalTriangleCount ?? "?"} triangles, ${report.info?.totalVertexCount ?? "?"} vertices)`,
  );
  for (const m of i.messages.filter((m) => m.severity <= 1).slice(0, 20)) {
    console.log(`  ${m.severity === 0 ? "error" : "warning"} ${m.code} at ${m.pointer ?? "-"}: ${m.message}`);
  }
  if (i.numErrors > 0 || i.numWarnings > 0) failed = true;
}
process.exit(failed ? 1 : 0);
