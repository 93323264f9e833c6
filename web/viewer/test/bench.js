// Measures `treerecon view` in headless Chromium: page load (to the first frame with every
// file drawn; cold = the server reads the file, warm = cached) and orbit frame times with the
// level of detail (points drawn while the camera moves) against drawing every point.
// usage: node bench.js CLI FILE... (results on stdout; bench/results/view.md records them)
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const { skip, findChromium, loadPlaywright, startViewer, launch } = require('./common');

const [cli, ...files] = process.argv.slice(2);
if (!cli || !files.length) { console.error('usage: node bench.js CLI FILE...'); process.exit(2); }
const chromium = findChromium();
if (!chromium) skip('no Chromium');
const playwright = loadPlaywright();

const stats = (a) => {
  const s = [...a].sort((x, y) => x - y);
  const q = (p) => s[Math.min(s.length - 1, Math.floor(p * s.length))];
  return { median: q(0.5), p95: q(0.95), fps: 1000 / q(0.5) };
};

(async () => {
  const out = fs.mkdtempSync(path.join(os.tmpdir(), 'treerecon-view-bench-'));
  const viewer = await startViewer(cli, files, out);
  const browser = await launch(chromium, playwright);
  try {
    for (const run of ['cold', 'warm']) {
      const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
      const t0 = Date.now();
      await page.goto(viewer.url);
      const dom = await page.evaluate(() => performance.getEntriesByType('navigation')[0].domContentLoadedEventEnd);
      await page.waitForFunction(() => window.tv && (window.tv.ready || window.tv.error), null, { timeout: 120000 });
      const ready = await page.evaluate(() => window.tv.loadMs);
      console.log(`${run} load: page shell (DOMContentLoaded) ${dom.toFixed(0)} ms, every layer drawn ${ready.toFixed(0)} ms (wall ${Date.now() - t0} ms)`);
      if (run === 'warm') {
        const n = await page.evaluate(() => window.tv.drawnPoints());
        for (const budget of [-1, 250000, 100000, 0]) {
          await page.selectOption('#budget', String(budget));
          await page.evaluate(() => window.tv.orbit(budget < 0 ? 30 : 5));  // warm up (auto: let it adapt)
          const dt = await page.evaluate((f) => window.tv.orbit(f), budget === 0 ? 20 : 60);
          const s = stats(dt);
          const drawn = await page.evaluate(() => window.tv.budget());
          const label = budget < 0 ? `auto (settled at ${drawn} points)` : `${budget && budget < n ? budget : n} points`;
          console.log(`orbit drawing ${label} of ${n}: median ${s.median.toFixed(1)} ms/frame (${s.fps.toFixed(1)} fps), p95 ${s.p95.toFixed(1)} ms`);
        }
      }
      await page.close();
    }
  } finally {
    await browser.close();
    viewer.proc.kill('SIGTERM');
    fs.rmSync(out, { recursive: true, force: true });
  }
})().catch((e) => { console.error(e); process.exit(1); });
