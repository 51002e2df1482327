// node clients/validate.js FILE...: the Khronos glTF validator's report of each file, one
// JSON line each: {"file", "errors", "warnings", "infos", "messages": [code: message]}.
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main() {
  for (const file of process.argv.slice(2)) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 100,
      externalResourceFunction: (uri) => new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) => (err ? reject(err) : resolve(new Uint8Array(data))));
      }),
    });
    const issues = report.issues;
    console.log(JSON.stringify({
      file, errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos,
      messages: issues.messages.filter((m) => m.severity <= 1).map((m) => `${m.code}: ${m.message} (${m.pointer || ''})`),
    }));
  }
}
main().catch((err) => { console.error(err); process.exit(1); });
