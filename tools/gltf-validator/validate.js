#!/usr/bin/env node
// Validates glTF files with the Khronos glTF validator (npm package gltf-validator).
// Prints one summary line per file plus every error and warning; exits 1 if any file has an
// error (or cannot be read), 0 otherwise. Usage: node validate.js FILE.glb...
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const severities = ['error', 'warning', 'info', 'hint'];

async function validateFile(file) {
  let bytes;
  try {
    bytes = fs.readFileSync(file);
  } catch (e) {
    console.log(`${file}: cannot read: ${e.message}`);
    return false;
  }
  const report = await validator.validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: 0,  // no limit
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
      fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)),
                  (err, data) => (err ? reject(err.toString()) : resolve(data)));
    }),
  });
  const issues = report.issues;
  console.log(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
              `${issues.numInfos} infos, ${issues.numHints} hints (glTF validator ${report.validatorVersion})`);
  for (const m of issues.messages) {
    if (m.severity <= 1) {
      console.log(`  ${severities[m.severity]} ${m.code} at ${m.pointer || m.offset || ''}: ${m.message}`);
    }
  }
  return issues.numErrors === 0;
}

(async () => {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    console.error('usage: validate.js FILE.glb...');
    process.exit(2);
  }
  let ok = true;
  for (const f of files) {
    try {
      ok = (await validateFile(f)) && ok;
    } catch (e) {
      console.log(`${f}: validator failed: ${e}`);
      ok = false;
    }
  }
  process.exit(ok ? 0 : 1);
})();
