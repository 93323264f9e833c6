// Reference LAZ decoder for the tests and the benchmark: decodes a LAZ file with laz-perf
// (WebAssembly build of hobuinc/laz-perf) and writes the raw point records, concatenated.
// Usage: node decode.js IN.laz OUT.bin  -> prints {"count","pointLength","format","decode_ms"}
'use strict';
const fs = require('fs');
const path = require('path');
const { createLazPerf } = require(path.join(__dirname, 'node_modules', 'laz-perf'));

async function main() {
  const [input, output] = process.argv.slice(2);
  if (!input || !output) {
    console.error('usage: node decode.js IN.laz OUT.bin');
    process.exit(2);
  }
  const lp = await createLazPerf();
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
  console.log(JSON.stringify({ count, pointLength: len, format, decode_ms: ms }));
}

main().catch((e) => {
  console.error(String(e && e.message ? e.message : e));
  process.exit(1);
});
