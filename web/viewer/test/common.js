// Shared by the end-to-end test and the benchmark: find Chromium and playwright-core (skip
// with exit code 77 when either is missing), start `treerecon view`, open the page.
'use strict';
const { spawn, execFileSync } = require('child_process');
const fs = require('fs');
const path = require('path');

const SKIP = 77;

function skip(why) {
  console.log(`SKIP: ${why}`);
  process.exit(SKIP);
}

function findChromium() {
  const candidates = [process.env.TREERECON_CHROMIUM, '/usr/bin/chromium', '/usr/bin/chromium-browser', '/usr/bin/google-chrome'];
  return candidates.find((c) => c && fs.existsSync(c));
}

function loadPlaywright() {
  const dir = path.join(__dirname, '..', 'node_modules', 'playwright-core');
  if (!fs.existsSync(dir)) skip(`${dir} is missing (run scripts/setup-deps.sh or npm ci --prefix web/viewer)`);
  return require(dir);
}

// Starts `treerecon view FILES --port 0 --out OUT`; resolves with {url, proc} once it prints its URL.
function startViewer(cli, files, out) {
  return new Promise((resolve, reject) => {
    const proc = spawn(cli, ['view', ...files, '--port', '0', '--out', out], { stdio: ['ignore', 'pipe', 'pipe'] });
    let text = '', err = '';
    const timer = setTimeout(() => reject(new Error(`treerecon view did not start: ${text} ${err}`)), 30000);
    proc.stdout.on('data', (d) => {
      text += d;
      const m = text.match(/(http:\/\/127\.0\.0\.1:\d+\/)/);
      if (m) { clearTimeout(timer); resolve({ url: m[1], proc, stderr: () => err }); }
    });
    proc.stderr.on('data', (d) => { err += d; });
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`treerecon view exited with ${code}: ${err}`)); });
  });
}

async function launch(chromiumPath, playwright) {
  return playwright.chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    // Software WebGL (no GPU on CI machines); the sandbox is unavailable as root in containers.
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
  });
}

function run(cmd, args) {
  return execFileSync(cmd, args, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
}

module.exports = { SKIP, skip, findChromium, loadPlaywright, startViewer, launch, run };
