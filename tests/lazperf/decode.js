// Reference LAZ decoder for the tests and the benchmark: decodes a LAZ file with laz-perf
// (WebAssembly build of hobuinc/laz-perf) and writes the raw point records, concatenated.
// Usage: node decode.js IN.laz OUT.bin [IN2.laz OUT2.bin ...]
//   -> one line per file: {"file","count","pointLength","format","decode_ms"}
'use strict';
const fs = require('fs');
const path = require('path');
const { createLazPerf } = require(path.join(__dirname, 'node_modules', 'laz-perf'));

function decode(lp, input, output) {
  const file = fs.readFileSync(input);
  const t0 = process.hrtime.bigint();
  const filePtr = lp._malloc(file.length);
  lp.HEAPU8.set(file, filePtr);
  const laz = new lp.LASZip();
  laz.open(filePtr, file.length);
  const count = laz.getCount();
  const len = laz.getPointLength();
  const out = Buffer.alloc(count * len);
  const ptPtr = lp._malloc(len);
  for (let i = 0; i < count; ++i) {
    laz.getPoint(ptPtr);
    out.set(lp.HEAPU8.subarray(ptPtr, ptPtr + len), i * len);
  }
  const ms = Number(process.hrtime.bigint() - t0) / 1e6;
  const format = laz.getPointFormat();
  laz.delete();
  lp._free(ptPtr);
  lp._free(filePtr);
  fs.writeFileSync(output, out);
  console.log(JSON.stringify({ file: input, count, pointLength: len, format, decode_ms: ms }));
}

async function main() {
  const args = process.argv.slice(2);
  if (args.length < 2 || args.length % 2 !== 0) {
    console.error('usage: node decode.js IN.laz OUT.bin [IN2.laz OUT2.bin ...]');
    process.exit(2);
  }
  const lp = await createLazPerf();
  let failed = 0;
  for (let i = 0; i < args.length; i += 2) {
    try {
      decode(lp, args[i], args[i + 1]);
    } catch (e) {
      // One bad file must not hide the others: report it, leave no output for it.
      console.error(args[i] + ': ' + String(e && e.message ? e.message : e));
      failed = 1;
    }
  }
  process.exit(failed);
}

main().catch((e) => {
  console.error(String(e && e.message ? e.message : e));
  process.exit(1);
});
