#!/usr/bin/env node
// Usage: node validate.js FILE.glb [FILE.glb ...]
// Runs the Khronos glTF validator on each file and prints one JSON line per file:
//   {"file", "errors", "warnings", "infos", "hints", "validatorVersion", "messages": [{code, message, severity, pointer}]}
// severity: 0 error, 1 warning, 2 info, 3 hint.
// Exit status: 0 all clean, 1 any file has errors or warnings (or could not be read/parsed), 2 usage.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function validateFile(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const dir = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 1000,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(dir, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  const issues = report.issues;
  return {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    validatorVersion: report.validatorVersion,
    messages: issues.messages.map((m) => ({
      code: m.code, message: m.message, severity: m.severity, pointer: m.pointer,
    })),
  };
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    process.stderr.write('usage: node validate.js FILE.glb [FILE.glb ...]\n');
    process.exit(2);
  }
  let bad = false;
  for (const file of files) {
    let result;
    try {
      result = await validateFile(file);
    } catch (e) {
      result = { file, errors: 1, warnings: 0, infos: 0, hints: 0,
        messages: [{ code: 'CANNOT_VALIDATE', message: String(e), severity: 0 }] };
    }
    if (result.errors > 0 || result.warnings > 0) bad = true;
    process.stdout.write(JSON.stringify(result) + '\n');
  }
  process.exit(bad ? 1 : 0);
}

main();
