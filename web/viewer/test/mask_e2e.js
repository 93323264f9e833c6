// The mask tool end to end (part of view_e2e): `treerecon view PHOTO.png` opens the mask tool
// with a synthetic photo; drag a box (GrabCut), paint a remove stroke, refine, undo and redo,
// apply the strokes as painted, paint with a touch drag, save (Ctrl+S) and grow (G); checks the
// masks against the drawn tree, the saved PNG and that the grown tree is drawn, with no page or
// console errors.
'use strict';
const fs = require('fs');
const path = require('path');
const zlib = require('zlib');
const { startViewer } = require('./common');

const CRC = new Int32Array(256).map((_, n) => { let c = n; for (let k = 0; k < 8; ++k) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1; return c; });
function crc32(buf) { let c = -1; for (const b of buf) c = CRC[(c ^ b) & 255] ^ (c >>> 8); return (c ^ -1) >>> 0; }
function chunk(type, data) {
  const out = Buffer.alloc(12 + data.length);
  out.writeUInt32BE(data.length, 0);
  out.write(type, 4, 'ascii');
  data.copy(out, 8);
  out.writeUInt32BE(crc32(out.subarray(4, 8 + data.length)), 8 + data.length);
  return out;
}
// An 8-bit RGB PNG.
function encodePng(w, h, rgb) {
  const raw = Buffer.alloc((3 * w + 1) * h);
  for (let y = 0; y < h; ++y) { raw[y * (3 * w + 1)] = 0; rgb.copy(raw, y * (3 * w + 1) + 1, 3 * w * y, 3 * w * (y + 1)); }
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(w, 0); ihdr.writeUInt32BE(h, 4); ihdr[8] = 8; ihdr[9] = 2;
  return Buffer.concat([Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]), chunk('IHDR', ihdr),
    chunk('IDAT', zlib.deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}
// A green crown and a brown trunk on a noisy sky above grass (as tests/view/mask_tool_test.cpp).
function syntheticPhoto(w, h) {
  const rgb = Buffer.alloc(3 * w * h), truth = new Uint8Array(w * h);
  let seed = 12345;
  const noise = () => { seed = (Math.imul(seed, 1664525) + 1013904223) >>> 0; return ((seed >>> 24) % 13) - 6; };
  const cx = 0.5 * w, cy = 0.375 * h, rx = 0.22 * w, ry = 0.23 * h;
  for (let y = 0; y < h; ++y) for (let x = 0; x < w; ++x) {
    const crown = ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2 <= 1;
    const trunk = x >= Math.floor(0.475 * w) && x < Math.floor(0.525 * w) && y >= cy && y < Math.floor(0.83 * h);
    let c = y >= Math.floor(0.79 * h) ? [110, 150, 70] : [150, 185, 230];
    if (crown) c = [40, 110, 35];
    if (trunk) c = [95, 70, 50];
    truth[y * w + x] = crown || trunk ? 1 : 0;
    for (let k = 0; k < 3; ++k) rgb[3 * (y * w + x) + k] = Math.min(255, Math.max(0, c[k] + noise()));
  }
  return { png: encodePng(w, h, rgb), truth };
}
function iou(a, b) {
  let inter = 0, uni = 0;
  for (let i = 0; i < a.length; ++i) { inter += a[i] && b[i] ? 1 : 0; uni += a[i] || b[i] ? 1 : 0; }
  return uni ? inter / uni : 1;
}

async function maskToolChecks(cli, browser, tmp, check) {
  const W = 480, H = 360;
  const dir = path.join(tmp, 'mask');
  fs.mkdirSync(path.join(dir, 'out'), { recursive: true });
  const { png, truth } = syntheticPhoto(W, H);
  const photo = path.join(dir, 'tree_photo.png');
  fs.writeFileSync(photo, png);
  const viewer = await startViewer(cli, [photo], path.join(dir, 'out'));
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    await page.goto(viewer.url);
    await page.waitForFunction(() => window.tv && window.tv.mask && window.tv.mask.info().photo && window.tv.mask.info().width, null, { timeout: 20000 });
    const info0 = await page.evaluate(() => window.tv.mask.info());
    check(info0.visible && info0.photo === 'tree_photo.png' && info0.width === W && info0.height === H,
      'treerecon view PHOTO.png opens the mask tool with the photo');
    const idle = () => page.evaluate(() => window.tv.mask.idle());
    const at = (x, y) => page.evaluate(([a, b]) => window.tv.mask.toScreen(a, b), [x, y]);
    const bits = () => page.evaluate(() => window.tv.mask.bits());

    // --- box: drag a rectangle around the tree
    const a = await at(0.2 * W, 0.08 * H), b = await at(0.8 * W, 0.88 * H);
    await page.keyboard.press('b');
    await page.mouse.move(a.x, a.y);
    await page.mouse.down();
    await page.mouse.move((a.x + b.x) / 2, (a.y + b.y) / 2, { steps: 5 });
    await page.mouse.move(b.x, b.y, { steps: 5 });
    const t0 = Date.now();
    await page.mouse.up();
    await page.waitForFunction(() => window.tv.mask.info().pixels > 0 || window.tv.mask.info().undo > 0, null, { timeout: 20000 });
    await idle();
    console.log(`box -> mask in ${Date.now() - t0} ms (round trip)`);
    const boxBits = await bits();
    const boxIou = boxBits ? iou(boxBits, truth) : 0;
    check(boxIou > 0.9, `the box mask matches the drawn tree (IoU ${boxIou.toFixed(3)})`);

    // --- remove brush: a stroke across the top of the crown, then refine with GrabCut
    await page.keyboard.press('r');
    const brush = await page.evaluate(() => +document.getElementById('mask-brush').value);
    const yCut = Math.round(0.375 * H - 0.23 * H + 3 * brush);  // a band through the crown's top
    const s0 = await at(0.3 * W, yCut), s1 = await at(0.7 * W, yCut);
    await page.mouse.move(s0.x, s0.y);
    await page.mouse.down();
    await page.mouse.move(s1.x, s1.y, { steps: 12 });
    await page.mouse.up();
    check((await page.evaluate(() => window.tv.mask.info().strokes)) === 1, 'the remove stroke is kept');
    await page.keyboard.press('Enter');
    await page.waitForFunction(() => !window.tv.mask.info().busy && window.tv.mask.info().undo >= 3, null, { timeout: 20000 });
    await idle();
    const refined = await bits();
    const onStroke = [];
    for (let x = Math.round(0.35 * W); x <= Math.round(0.65 * W); x += 4) onStroke.push(refined[yCut * W + x]);
    check(onStroke.every((v) => v === 0), `refine: the remove stroke's pixels are background (${onStroke.length} checked)`);
    const below = refined[Math.round(0.45 * H) * W + Math.round(0.5 * W)];
    check(below === 1, 'refine: the crown below the stroke stays tree');

    // --- undo brings the box mask back, apply strokes (paint) cuts the band exactly
    await page.keyboard.press('Control+z');
    await idle();
    const undone = await bits();
    check(iou(undone, boxBits) === 1, 'undo restores the previous mask');
    await page.keyboard.press('Control+z');
    await idle();
    check((await page.evaluate(() => window.tv.mask.info().strokes)) === 0, 'a second undo removes the stroke');
    await page.keyboard.press('Control+Shift+z');
    await idle();
    const redone = await page.evaluate(() => window.tv.mask.info());
    check(redone.strokes === 1 && redone.redo === 1, 'redo brings the stroke back');
    await page.keyboard.press('p');
    await idle();
    const painted = await bits();
    check(painted[yCut * W + Math.round(0.5 * W)] === 0 && painted[Math.round(0.45 * H) * W + Math.round(0.5 * W)] === 1,
      'apply strokes removes the band as painted');
    await page.screenshot({ path: path.join(dir, 'mask.png') });
    const finalIou = iou(painted, truth);
    check(finalIou > 0.8, `the edited mask still matches the tree (IoU ${finalIou.toFixed(3)})`);

    // --- touch: a one-finger drag paints a stroke too (pointer events)
    const cdp = await page.context().newCDPSession(page);
    await cdp.send('Emulation.setTouchEmulationEnabled', { enabled: true, maxTouchPoints: 1 });
    const u0 = await at(0.1 * W, 0.1 * H), u1 = await at(0.1 * W, 0.5 * H);
    const touch = (type, p) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: p ? [{ x: p.x, y: p.y }] : [] });
    await touch('touchStart', u0);
    for (let k = 1; k <= 10; ++k) await touch('touchMove', { x: u0.x, y: u0.y + (u1.y - u0.y) * k / 10 });
    await touch('touchEnd');
    const touched = (await page.evaluate(() => window.tv.mask.strokes())).pop();
    check(touched && touched.mode === 'remove' && touched.points.length >= 5 &&
      Math.abs(touched.points[touched.points.length - 1][1] - 0.5 * H) < 3, `a touch drag paints a stroke (${touched ? touched.points.length : 0} points)`);
    await cdp.send('Emulation.setTouchEmulationEnabled', { enabled: false });

    // --- save (Ctrl+S) and grow (G)
    await page.mouse.move(5, 5);
    await page.keyboard.press('Control+s');
    await page.waitForFunction(() => window.tv.mask.info().saved, null, { timeout: 10000 });
    const saved = path.join(dir, 'out', 'tree_photo_mask.png');
    const bytes = fs.existsSync(saved) ? fs.readFileSync(saved) : Buffer.alloc(0);
    check(bytes.length > 8 && bytes.readUInt32BE(16) === W && bytes.readUInt32BE(20) === H,
      `Ctrl+S wrote ${path.basename(saved)} (${W} x ${H} PNG)`);
    await page.keyboard.press('g');
    const t1 = Date.now();
    await page.waitForFunction(() => Object.keys(window.tv.state.meshes).some((n) => n.endsWith('.glb')) ||
      /grow failed/.test(document.getElementById('status').textContent), null, { timeout: 90000 });
    const grown = await page.evaluate(() => Object.keys(window.tv.state.meshes).filter((n) => n.endsWith('.glb')));
    console.log(`grow from the saved mask: ${Date.now() - t1} ms (${grown.join(', ')})`);
    check(grown.length === 1 && fs.existsSync(path.join(dir, 'out', grown[0])), 'G grows a tree from the saved mask and writes its .glb');
    check(!(await page.evaluate(() => window.tv.mask.info().visible)), 'the 3D view is shown after growing');
    const meshInfo = await page.evaluate((n) => {
      let tris = 0;
      window.tv.state.meshes[n].group.traverse((o) => { if (o.isMesh) tris += (o.geometry.index ? o.geometry.index.count : o.geometry.attributes.position.count) / 3; });
      return tris;
    }, grown[0] || '');
    check(meshInfo > 100, `the grown tree mesh is in the scene (${Math.round(meshInfo)} triangles)`);
    await page.screenshot({ path: path.join(dir, 'grown.png') });
    check(errors.length === 0, `no page or console errors in the mask tool ${errors.join('; ')}`);
  } finally {
    viewer.proc.kill('SIGTERM');
  }
}

module.exports = { maskToolChecks, syntheticPhoto, encodePng };
