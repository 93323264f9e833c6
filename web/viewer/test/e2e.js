// End-to-end test of `treerecon view` in headless Chromium (registered in ctest as view_e2e):
// loads a cloud and a skeleton made by `treerecon skeleton`, performs every edit operation
// through the page's mouse and keyboard gestures, undoes and redoes, saves, and checks that
// `treerecon edit` with the saved script reproduces the saved skeleton byte for byte; then
// checks a screenshot shows the tree; then the mask tool (mask_e2e.js). Exit 77 = skipped (no Chromium or node_modules).
// usage: node e2e.js CLI SOURCE_DIR TMP_DIR
'use strict';
const fs = require('fs');
const path = require('path');
const { skip, findChromium, loadPlaywright, startViewer, launch, run } = require('./common');
const { maskToolChecks } = require('./mask_e2e');

const [cli, source, tmpBase] = process.argv.slice(2);
if (!cli || !source || !tmpBase) { console.error('usage: node e2e.js CLI SOURCE_DIR TMP_DIR'); process.exit(2); }
const chromium = findChromium();
if (!chromium) skip('no Chromium (apt-get install chromium, or set TREERECON_CHROMIUM)');
const playwright = loadPlaywright();

let failures = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures++;
}

// Screen positions of all nodes; a node is usable for a click when no other node is within 3 px (the page picks the nearest).
async function screen(page) {
  return page.evaluate(() => {
    const d = window.tv.draft();
    return d.nodes.map((n) => ({ ...n, s: window.tv.nodeScreen(n.id) }));
  });
}
function isolated(nodes, n, px = 3) {
  return nodes.every((m) => m.id === n.id || Math.hypot(m.s.x - n.s.x, m.s.y - n.s.y) > px);
}
function structure(nodes) {
  const byId = new Map(nodes.map((n) => [n.id, { ...n, children: [] }]));
  for (const n of byId.values()) if (n.parent >= 0 && byId.has(n.parent)) byId.get(n.parent).children.push(n.id);
  return byId;
}
async function click(page, n, modifiers = []) {
  for (const m of modifiers) await page.keyboard.down(m);
  await page.mouse.click(n.s.x, n.s.y);
  for (const m of modifiers) await page.keyboard.up(m);
}
async function idle(page) { await page.evaluate(() => window.tv.idle()); }
async function edits(page) { return page.evaluate(() => window.tv.edits().map((e) => ({ ...e }))); }
async function lastEdit(page) { const e = await edits(page); return e[e.length - 1]; }

(async () => {
  const tmp = path.join(tmpBase, 'view_e2e');
  fs.rmSync(tmp, { recursive: true, force: true });
  fs.mkdirSync(path.join(tmp, 'out'), { recursive: true });
  const cloud = path.join(source, 'examples', 'scan_small.xyz');
  const clean = path.join(tmp, 'scan_small_clean.ply');
  const skel = path.join(tmp, 'scan_small_skeleton.json');
  run(cli, ['-q', 'clean', cloud, '-o', clean]);
  run(cli, ['-q', 'skeleton', clean, '-o', skel]);
  const viewer = await startViewer(cli, [clean, skel], path.join(tmp, 'out'));
  const browser = await launch(chromium, playwright);
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    const t0 = Date.now();
    await page.goto(viewer.url);
    await page.waitForFunction(() => window.tv && (window.tv.ready || window.tv.error), null, { timeout: 20000 });
    console.log(`page ready in ${Date.now() - t0} ms (page clock ${Math.round(await page.evaluate(() => window.tv.loadMs))} ms)`);
    check(!(await page.evaluate(() => window.tv.error)), 'page loaded without error');
    const counts = await page.evaluate(() => [window.tv.drawnPoints(), Object.values(window.tv.state.clouds)[0].n]);
    check(counts[1] > 5000 && counts[0] === counts[1], `cloud drawn with all its ${counts[1]} points at rest`);
    // Look at the tree from the front, a little from above.
    await page.evaluate(() => { window.tv.frame(); window.tv.setView(0, 10); });

    // --- screenshot: the tree is drawn (non-background pixels where the skeleton projects)
    let nodes = await screen(page);
    const xs = nodes.map((n) => n.s.x), ys = nodes.map((n) => n.s.y);
    const box = { x: Math.min(...xs), y: Math.min(...ys), w: Math.max(...xs) - Math.min(...xs), h: Math.max(...ys) - Math.min(...ys) };
    const shot = await page.evaluate(async (b) => {
      const c = document.querySelector('#view canvas');
      const r = c.getBoundingClientRect();
      const g = document.createElement('canvas');
      g.width = r.width; g.height = r.height;
      const ctx = g.getContext('2d');
      ctx.drawImage(c, 0, 0, r.width, r.height);
      const px = ctx.getImageData(0, 0, r.width, r.height).data;
      let inside = 0, insideDrawn = 0, outside = 0, outsideDrawn = 0;
      for (let y = 0; y < r.height; ++y) for (let x = 0; x < r.width; ++x) {
        const i = 4 * (y * r.width + x);
        const bg = Math.abs(px[i] - 238) + Math.abs(px[i + 1] - 241) + Math.abs(px[i + 2] - 245) < 12;
        const cx = x + r.left, cy = y + r.top;
        const inBox = cx >= b.x - 30 && cx <= b.x + b.w + 30 && cy >= b.y - 30 && cy <= b.y + b.h + 30;
        if (inBox) { inside++; if (!bg) insideDrawn++; } else { outside++; if (!bg) outsideDrawn++; }
      }
      return { inside, insideDrawn, outside, outsideDrawn };
    }, box);
    await page.screenshot({ path: path.join(tmp, 'view.png') });
    const fill = shot.insideDrawn / Math.max(1, shot.inside);
    console.log(`tree region ${Math.round(box.w)}x${Math.round(box.h)} px: ${(100 * fill).toFixed(1)} % drawn; outside ${(100 * shot.outsideDrawn / Math.max(1, shot.outside)).toFixed(2)} % drawn`);
    check(box.w > 40 && box.h > 150, 'the tree spans a sensible screen region');
    check(fill > 0.08, 'non-background pixels fill the tree region');
    check(shot.outsideDrawn / Math.max(1, shot.outside) < 0.2 * fill, 'few drawn pixels outside the tree region');

    // Hide the cloud so edits are judged on the skeleton alone (the cloud does not take clicks anyway).
    await page.click('#layer-cloud');
    await page.mouse.move(5, 5);

    nodes = await screen(page);
    let s = structure(nodes);
    const root = await page.evaluate(() => window.tv.draft().root);
    const tips = [...s.values()].filter((n) => n.children.length === 0 && isolated(nodes, n));
    check(tips.length >= 3, `skeleton has usable tips (${tips.length})`);
    const startCount = nodes.length;

    // --- drag: Ctrl+drag a tip
    const t1 = tips[0];
    await page.keyboard.down('Control');
    await page.mouse.move(t1.s.x, t1.s.y);
    await page.mouse.down();
    await page.mouse.move(t1.s.x + 15, t1.s.y - 10, { steps: 4 });
    await page.mouse.move(t1.s.x + 30, t1.s.y - 20, { steps: 4 });
    await page.mouse.up();
    await page.keyboard.up('Control');
    await idle(page);
    let e = await lastEdit(page);
    check(e && e.op === 'drag' && e.node === t1.id, `drag applied to node ${t1.id}`);
    nodes = await screen(page);
    const moved = nodes.find((n) => n.id === t1.id);
    check(moved && Math.hypot(moved.s.x - t1.s.x - 30, moved.s.y - t1.s.y + 20) < 3, 'dragged node follows the pointer');

    // --- bend: Ctrl+Shift+drag a node on the stem, halfway up
    s = structure(nodes);
    const stemNodes = [];
    for (let id = root; id !== undefined;) {
      const n = s.get(id);
      stemNodes.push(n);
      id = n.children.length ? n.children.reduce((a, b) => (s.get(a).r >= s.get(b).r ? a : b)) : undefined;
    }
    const mid = stemNodes.slice(2).find((n) => n.children.length === 1 && isolated(nodes, n)) || stemNodes[Math.floor(stemNodes.length / 2)];
    await page.keyboard.down('Control');
    await page.keyboard.down('Shift');
    await page.mouse.move(mid.s.x, mid.s.y);
    await page.mouse.down();
    await page.mouse.move(mid.s.x + 20, mid.s.y, { steps: 5 });
    await page.mouse.up();
    await page.keyboard.up('Shift');
    await page.keyboard.up('Control');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'bend' && e.node === mid.id && e.falloff === 0.5, `bend applied to node ${mid.id} (falloff 0.5 m)`);
    nodes = await screen(page);
    const bentNeighbours = nodes.filter((n) => n.id !== mid.id && stemNodes.some((m) => m.id === n.id) &&
      Math.hypot(...n.p.map((v, i) => v - s.get(n.id).p[i])) > 1e-6).length;
    check(bentNeighbours > 0, `bend moved ${bentNeighbours} neighbouring stem nodes too`);

    // --- split then connect: cut a mid-curve node off a branch and hang it on a tip
    s = structure(nodes);
    const onCurve = [...s.values()].filter((n) => n.parent >= 0 && n.children.length === 1 && isolated(nodes, n) &&
      !stemNodes.some((m) => m.id === n.id) && s.get(n.parent).children.length === 1);
    const cut = onCurve[0];
    check(!!cut, 'found a node on a lateral branch to split');
    await click(page, cut);
    await page.keyboard.press('s');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'split' && e.node === cut.id, `split at node ${cut.id}`);
    check((await page.evaluate((id) => window.tv.draft().nodes.find((n) => n.id === id).parent, cut.id)) === -1, 'split part floats');
    nodes = await screen(page);
    s = structure(nodes);
    // A tip of the main tree, away from the cut part.
    const inPart = new Set();
    for (const st = [cut.id]; st.length;) { const id = st.pop(); inPart.add(id); st.push(...s.get(id).children); }
    const hang = [...s.values()].find((n) => n.children.length === 0 && !inPart.has(n.id) && n.id !== t1.id && isolated(nodes, n));
    await click(page, hang);
    await click(page, nodes.find((n) => n.id === cut.id), ['Shift']);
    await page.keyboard.press('c');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'connect' && e.a === hang.id && e.b === cut.id, `connect ${hang.id} and ${cut.id}`);
    check((await page.evaluate((id) => window.tv.draft().nodes.find((n) => n.id === id).parent, cut.id)) === hang.id, 'part hangs below the tip');

    // --- extend: E (one spacing) on a tip, then Alt+click twice
    nodes = await screen(page);
    s = structure(nodes);
    // The most isolated remaining tip on screen (clicking picks the nearest node within a few px).
    const separation = (n) => Math.min(...nodes.filter((m) => m.id !== n.id).map((m) => Math.hypot(m.s.x - n.s.x, m.s.y - n.s.y)));
    // Prefer a tip outside the re-hung part; a small skeleton may have none left.
    const freeTips = [...s.values()].filter((n) => n.children.length === 0 && n.id !== t1.id);
    const outside = freeTips.filter((n) => !inPart.has(n.id));
    const tips2 = outside.length ? outside : freeTips;
    const tip2 = tips2.sort((a, b) => separation(b) - separation(a))[0];
    check(!!tip2, `a second free tip to extend (separation ${tip2 ? separation(tip2).toFixed(1) : '-'} px)`);
    await click(page, tip2);
    await page.keyboard.press('e');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'extend' && e.node === tip2.id && e.points.length === 1, `E extends node ${tip2.id}`);
    const nextId = await page.evaluate(() => window.tv.draft().next_id);
    await page.keyboard.down('Alt');
    await page.mouse.click(tip2.s.x + 40, tip2.s.y - 40);
    await page.keyboard.up('Alt');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'extend' && e.node === nextId - 1, `Alt+click extends the new end point ${nextId - 1}`);
    check((await page.evaluate(() => window.tv.draft().nodes.length)) === startCount + 2, 'two nodes added');

    // --- trim: a junction's child branch beyond a node
    nodes = await screen(page);
    s = structure(nodes);
    // The candidate that cuts off the fewest nodes, so laterals remain for the delete below.
    const size = (id) => { let k = 0; for (const st = [id]; st.length; ++k) st.push(...s.get(st.pop()).children); return k; };
    const trimAt = [...s.values()].filter((n) => n.children.length === 1 && !stemNodes.some((m) => m.id === n.id) &&
      isolated(nodes, n) && s.get(n.children[0]).children.length >= 1)
      .sort((a, b) => size(a.id) - size(b.id))[0];
    await click(page, trimAt);
    await page.keyboard.press('t');
    await idle(page);
    e = await lastEdit(page);
    check(e && e.op === 'trim' && e.node === trimAt.id, `trim beyond node ${trimAt.id}`);
    check((await page.evaluate((id) => window.tv.draft().nodes.filter((n) => n.parent === id).length, trimAt.id)) === 0, 'trimmed node is a tip');

    // --- delete: a lateral curve
    nodes = await screen(page);
    s = structure(nodes);
    const stemIds = new Set(stemNodes.map((n) => n.id));
    const sep = (n) => Math.min(...nodes.filter((m) => m.id !== n.id).map((m) => Math.hypot(m.s.x - n.s.x, m.s.y - n.s.y)));
    // A lateral node, preferably not the first of its curve; a small skeleton may only have those.
    const lateral = [...s.values()].filter((n) => !stemIds.has(n.id) && n.parent >= 0 && n.children.length <= 1 && n.id !== trimAt.id);
    const inner = lateral.filter((n) => !stemIds.has(n.parent));
    const del = (inner.length ? inner : lateral).sort((a, b) => sep(b) - sep(a))[0];
    check(!!del && sep(del) > 2, `a lateral node to delete (separation ${del ? sep(del).toFixed(1) : '-'} px)`);
    const before = nodes.length;
    await click(page, del);
    await page.keyboard.press('Delete');
    await idle(page);
    e = await lastEdit(page);
    const after = await page.evaluate(() => window.tv.draft().nodes.length);
    check(e && e.op === 'delete' && e.node === del.id, `delete the curve holding node ${del.id}`);
    check(after < before, `delete removed ${before - after} nodes`);

    // --- undo / redo
    const n0 = (await edits(page)).length;
    await page.keyboard.press('Control+z');
    await idle(page);
    check((await edits(page)).length === n0 - 1 && (await page.evaluate(() => window.tv.draft().nodes.length)) === before, 'undo restores the deleted curve');
    await page.keyboard.press('Control+Shift+z');
    await idle(page);
    check((await edits(page)).length === n0 && (await page.evaluate(() => window.tv.draft().nodes.length)) === after, 'redo deletes it again');

    // A refused edit (connect with one node) leaves the script unchanged and says why.
    await page.keyboard.press('Escape');
    await page.keyboard.press('c');
    await idle(page);
    check((await edits(page)).length === n0, 'a refused edit does not enter the script');
    check(/select two end points/.test(await page.textContent('#status')), 'and the status line says why');

    // --- save (Ctrl+S) and reproduce with `treerecon edit`
    await page.fill('#save-name', 'scan_small_edited.json');
    await page.mouse.move(5, 5);
    await page.keyboard.press('Control+s');
    await idle(page);
    const out = path.join(tmp, 'out');
    const script = path.join(out, 'scan_small_edited.edits.json');
    const saved = path.join(out, 'scan_small_edited.json');
    check(fs.existsSync(script) && fs.existsSync(saved), 'Ctrl+S wrote the edit script and the skeleton');
    const ops = JSON.parse(fs.readFileSync(script, 'utf8')).edits.map((x) => x.op);
    check(['drag', 'bend', 'split', 'connect', 'extend', 'trim', 'delete'].every((o) => ops.includes(o)), `script holds every op (${ops.join(' ')})`);
    const again = path.join(tmp, 'again.json');
    run(cli, ['-q', 'edit', skel, '-o', again, '--edits', script]);
    check(fs.readFileSync(again, 'utf8') === fs.readFileSync(saved, 'utf8'), 'treerecon edit with the saved script gives the same skeleton, byte for byte');
    const pageNodes = await page.evaluate(() => window.tv.draft().nodes.length);
    check(JSON.parse(fs.readFileSync(saved, 'utf8')).nodes.length === pageNodes, `saved skeleton has the page's ${pageNodes} nodes`);
    check(errors.length === 0, `no page errors ${errors.join('; ')}`);

    // --- the mask tool, on a second viewer started with a photo only
    await maskToolChecks(cli, browser, tmp, check);
  } finally {
    await browser.close();
    viewer.proc.kill('SIGTERM');
  }
  console.log(failures ? `${failures} checks failed` : 'all checks passed');
  process.exit(failures ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(1); });
