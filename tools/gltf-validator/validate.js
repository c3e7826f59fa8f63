// Validates glTF files with the Khronos validator (npm package gltf-validator): one JSON line
// per file with its error and warning counts; exit 1 if any file has an error.
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');
(async () => {
  let failed = false;
  for (const file of process.argv.slice(2)) {
    const data = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(data, {
      uri: path.basename(file),
      externalResourceFunction: (uri) =>
        Promise.reject(new Error(`external resource ${uri}`)),
    });
    const errors = report.issues.messages.filter((m) => m.severity === 0);
    console.log(JSON.stringify({ file, errors: report.issues.numErrors, warnings: report.issues.numWarnings, first: errors.slice(0, 3).map((m) => `${m.code} ${m.pointer || ''} ${m.message}`) }));
    if (report.issues.numErrors > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(2); });
