// treerecon view: the page. Layers (cloud, skeleton, mesh, SDF volume, cylinder stack), the
// skeleton editor (edit-script operations applied by the server, so the page shows exactly what
// `treerecon edit` will produce), the single-view and scan panels. docs/view.md.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const $ = (id) => document.getElementById(id);
const enc = encodeURIComponent;

// ---------------------------------------------------------------- server API
async function api(path, opts) {
  const r = await fetch(path, opts);
  if (!r.ok) {
    let msg = '';
    try { msg = (await r.json()).error; } catch (e) { msg = r.statusText; }
    const err = new Error(msg || `HTTP ${r.status}`);
    err.status = r.status;
    throw err;
  }
  return r;
}
const getJSON = async (p) => (await api(p)).json();
const getBytes = async (p) => (await api(p)).arrayBuffer();
const postJSON = async (p, body) =>
  (await api(p, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) })).json();

function status(text, isError = false) {
  const s = $('status');
  s.textContent = text;
  s.className = isError ? 'error' : '';
}

// ---------------------------------------------------------------- scene
const view = $('view');
// No MSAA: points need none, and it multiplies the fill cost (4x with software WebGL).
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
view.prepend(renderer.domElement);  // first: `#view canvas` is the 3D view (the mask tool's canvas follows)
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef1f5);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 20000);
camera.up.set(0, 0, 1);  // scans are Z-up; Y-up data (glTF, volumes) is rotated into this frame
camera.position.set(6, -10, 4);
scene.add(new THREE.HemisphereLight(0xffffff, 0x7a7060, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(5, -8, 12);
scene.add(sun);

const state = {
  files: [], origin: null, clouds: {}, meshes: {}, volumes: {}, skeletons: {},
  edit: null,  // {name, draft, edits, redo, selection, group}
  interacting: false, budget: -1, adaptive: 250000, colourMode: 'height', frames: [], grown: new Set(),
};

let dirty = true;
const redraw = () => { dirty = true; };
function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(1, h);
  camera.updateProjectionMatrix();
  redraw();
}
window.addEventListener('resize', resize);

// A node of the data frame (world coordinates, metres) relative to the scene origin.
function sceneOrigin() { return state.origin || [0, 0, 0]; }
// Group for data at world coordinates: shifted by the scene origin, and for Y-up data rotated
// so +Y becomes +Z (x, y, z) -> (x, -z, y).
function frameGroup(yUp) {
  const outer = new THREE.Group();
  const o = sceneOrigin();
  outer.position.set(-o[0], -o[1], -o[2]);
  const inner = new THREE.Group();
  if (yUp) inner.rotation.x = Math.PI / 2;
  outer.add(inner);
  scene.add(outer);
  return { outer, inner };
}

// ---------------------------------------------------------------- colour ramps
function ramp(t) {  // viridis-like, t in [0, 1]
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  t = Math.min(1, Math.max(0, t)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(t)), f = t - i;
  return stops[i].map((v, k) => v + f * (stops[i + 1][k] - v));
}
function errorRamp(t) {  // green -> yellow -> red
  t = Math.min(1, Math.max(0, t));
  return t < 0.5 ? [40 + 430 * t, 170, 60] : [255, 170 - 300 * (t - 0.5), 40];
}

// ---------------------------------------------------------------- clouds
function decodeCloud(buf) {
  const dv = new DataView(buf);
  const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
  if (magic !== 'TRVC' || dv.getUint32(4, true) !== 1) throw new Error('not a treerecon view cloud');
  const n = dv.getUint32(8, true), flags = dv.getUint32(12, true);
  const origin = [dv.getFloat64(16, true), dv.getFloat64(24, true), dv.getFloat64(32, true)];
  const min = [dv.getFloat32(40, true), dv.getFloat32(44, true), dv.getFloat32(48, true)];
  const max = [dv.getFloat32(52, true), dv.getFloat32(56, true), dv.getFloat32(60, true)];
  const positions = new Float32Array(buf, 64, 3 * n);
  const rgb = flags & 1 ? new Uint8Array(buf, 64 + 12 * n, 3 * n) : null;
  return { n, yUp: !!(flags & 2), origin, min, max, positions, rgb };
}

async function loadCloud(name) {
  const c = decodeCloud(await getBytes('/api/cloud?name=' + enc(name)));
  if (!state.origin) state.origin = c.origin;
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(c.positions, 3));
  g.setAttribute('color', new THREE.BufferAttribute(new Uint8Array(3 * c.n), 3, true));
  g.boundingBox = new THREE.Box3(new THREE.Vector3(...c.min), new THREE.Vector3(...c.max));
  g.boundingSphere = g.boundingBox.getBoundingSphere(new THREE.Sphere());
  const m = new THREE.PointsMaterial({ size: +$('point-size').value, sizeAttenuation: false, vertexColors: true });
  const pts = new THREE.Points(g, m);
  const fr = frameGroup(c.yUp);
  // Positions are relative to the cloud's own origin: place it at origin - scene origin.
  fr.outer.position.set(c.origin[0] - sceneOrigin()[0], c.origin[1] - sceneOrigin()[1], c.origin[2] - sceneOrigin()[2]);
  fr.inner.add(pts);
  state.clouds[name] = { ...c, points: pts, group: fr.outer, error: null };
  colourCloud(name);
  applyBudget();
}

async function colourCloud(name) {
  const c = state.clouds[name];
  const col = c.points.geometry.getAttribute('color');
  const out = col.array, n = c.n, p = c.positions;
  const mode = state.colourMode;
  let legend = '';
  if (mode === 'error') {
    const mesh = Object.keys(state.meshes)[0];
    if (!mesh) {
      status('colour by error needs a mesh (load a .glb/.obj/.ply mesh)', true);
    } else {
      try {
        if (!c.error || c.errorMesh !== mesh) {
          status(`computing point-to-mesh distances for ${name}...`);
          c.error = new Float32Array(await getBytes(`/api/cloud_error?cloud=${enc(name)}&mesh=${enc(mesh)}`));
          c.errorMesh = mesh;
          status('');
        }
        const sorted = Float32Array.from(c.error).sort();
        const p95 = Math.max(1e-6, sorted[Math.floor(0.95 * (sorted.length - 1))] || 0);
        for (let i = 0; i < n; ++i) {
          const v = errorRamp(c.error[i] / p95);
          out[3 * i] = v[0]; out[3 * i + 1] = v[1]; out[3 * i + 2] = v[2];
        }
        legend = `error to ${mesh}: green 0 m, yellow ${(p95 / 2).toFixed(3)} m, red >= ${p95.toFixed(3)} m (95th percentile); median ${sorted[Math.floor(sorted.length / 2)].toFixed(4)} m`;
        col.needsUpdate = true;
        $('error-legend').textContent = legend;
        redraw();
        return;
      } catch (e) {
        status('error colours: ' + e.message, true);
      }
    }
  }
  if (mode === 'rgb' && c.rgb) {
    out.set(c.rgb);
  } else {
    const axis = c.yUp ? 1 : 2, lo = c.min[axis], span = Math.max(1e-9, c.max[axis] - lo);
    for (let i = 0; i < n; ++i) {
      const v = ramp((p[3 * i + axis] - lo) / span);
      out[3 * i] = v[0]; out[3 * i + 1] = v[1]; out[3 * i + 2] = v[2];
    }
  }
  $('error-legend').textContent = legend;
  col.needsUpdate = true;
  redraw();
}

// Level of detail: the server sends points in random order, so a prefix is a uniform subsample.
// While the camera moves only `budget` points are drawn (shared by all clouds); at rest, all.
// budget -1 (auto): start at 250,000 points and adapt to the measured frame interval so the
// camera keeps ~30 frames per second on any hardware (between 20,000 and 2,000,000 points).
function currentBudget() { return state.budget < 0 ? state.adaptive : state.budget; }
function applyBudget() {
  const names = Object.keys(state.clouds);
  const total = names.reduce((s, k) => s + state.clouds[k].n, 0);
  const budget = currentBudget();
  for (const k of names) {
    const c = state.clouds[k];
    const limited = state.interacting && budget > 0 && total > budget;
    c.points.geometry.setDrawRange(0, limited ? Math.ceil(c.n * budget / total) : c.n);
  }
  redraw();
}
let lastInteractiveFrame = null;
function adaptBudget(now) {
  if (state.budget >= 0 || !state.interacting) { lastInteractiveFrame = null; return; }
  if (lastInteractiveFrame !== null) {
    const dt = now - lastInteractiveFrame;
    const scale = Math.min(1.5, Math.max(0.25, 33 / Math.max(1, dt)));
    if (dt > 40 || dt < 25) {
      state.adaptive = Math.round(Math.min(2e6, Math.max(2e4, state.adaptive * scale)));
      applyBudget();
    }
  }
  lastInteractiveFrame = now;
}

// ---------------------------------------------------------------- meshes
const gltfLoader = new GLTFLoader();
async function loadMesh(name) {
  const buf = await getBytes('/api/mesh?name=' + enc(name));
  const gltf = await gltfLoader.parseAsync(buf, '');
  const fr = frameGroup(true);  // glTF is Y-up
  const parts = { bark: [], leaves: [] };
  gltf.scene.traverse((o) => {
    if (/_LOD[1-9]$/.test(o.name)) o.visible = false;  // show the finest level only
    if (o.isMesh) {
      const mn = (o.material && o.material.name || '').toLowerCase();
      (mn.includes('lea') ? parts.leaves : parts.bark).push(o);
      if (o.material) o.material.side = THREE.DoubleSide;
    }
  });
  fr.inner.add(gltf.scene);
  state.meshes[name] = { group: fr.outer, inner: fr.inner, parts };
  updateMeshLayers();
  placeSideBySide();
}
function updateMeshLayers() {
  for (const m of Object.values(state.meshes)) {
    m.parts.bark.forEach((o) => { o.visible = $('layer-bark').checked; });
    m.parts.leaves.forEach((o) => { o.visible = $('layer-leaves').checked; });
  }
  redraw();
}
// Grown trees stand beside the volume they were grown in (single-view comparison).
function placeSideBySide() {
  const vol = Object.values(state.volumes)[0];
  const width = vol ? vol.bmax[0] - vol.bmin[0] : 0;
  for (const [name, m] of Object.entries(state.meshes)) {
    m.inner.position.x = vol && state.grown.has(name) ? 1.3 * width : 0;
  }
  redraw();
}

// ---------------------------------------------------------------- SDF volume
// The fragment shader is the `treerecon volume --glsl` code (the same SDF as the CPU renderer,
// include/treerecon/sdf/glsl.h) with its Shadertoy mainImage replaced by a ray marcher in the
// volume's frame that writes depth, so the volume composites with the other layers.
function volumeShader(glsl) {
  const cut = glsl.indexOf('void mainImage');
  if (cut < 0) throw new Error('unexpected volume shader');
  return glsl.slice(0, cut) + `
// sdf(p) with the primitives pruned by height: they are sorted and do not overlap in y, so the
// vertical gap bounds each one's distance from below and grows away from p.y; walking out from
// the primitive at p.y until the gap exceeds the second-nearest distance finds the same two
// nearest primitives as sdf()'s full loop, hence the same value.
// The vertical gap between p.y and primitive q: a lower bound of its distance. q is
// vec4(c, a, y_mid, half_height), or vec4(c0, a0, y0, y1) for a loft piece (glsl.h); both sorted
// by height, so P[i].z orders them.
float gapY(vec4 q, float y) {
#if KIND == 3
  return max(q.z - y, y - q.w);
#else
  return abs(y - q.z) - q.w;
#endif
}
float sdfStack(vec3 p) {
#if KIND == 1
  return sdf(p);
#else
  int lo = 0, hi = N - 1;
  while (lo < hi) { int mid = (lo + hi + 1) / 2; if (P[mid].z <= p.y) lo = mid; else hi = mid - 1; }
  float d1 = 1e20, d2 = 1e20;
  for (int i = lo; i < N; ++i) {
    if (gapY(P[i], p.y) > d2) break;
    float d = prim(i, p);
    if (d < d1) { d2 = d1; d1 = d; } else if (d < d2) { d2 = d; }
  }
  for (int i = lo - 1; i >= 0; --i) {
    if (gapY(P[i], p.y) > d2) break;
    float d = prim(i, p);
    if (d < d1) { d2 = d1; d1 = d; } else if (d < d2) { d2 = d; }
  }
  float f = N > 1 ? smin(d1, d2, BLEND) : d1;
  if (ASYM > 0.0) {
    float m = 0.0;
    for (int i = 0; i < 4; ++i) m += sin(dot(WAVES[i].xyz, p) + WAVES[i].w);
    m = 0.5 + 0.125 * m;
    f = (f + ASYM * min(abs(p.z), ASYM_S) * m) / LIP;
  }
  return f;
#endif
}
vec3 normalStack(vec3 p, float e) {
  const vec2 k = vec2(1.0, -1.0);
  return normalize(k.xyy * sdfStack(p + k.xyy * e) + k.yyx * sdfStack(p + k.yyx * e) +
                   k.yxy * sdfStack(p + k.yxy * e) + vec3(k.x) * sdfStack(p + vec3(k.x) * e));
}
float occlusionStack(vec3 p, vec3 n, float span) {
  float occ = 0.0, w = 1.0;
  for (int i = 1; i <= 5; ++i) {
    float h = span * float(i);
    occ += w * (h - sdfStack(p + h * n));
    w *= 0.6;
  }
  return clamp(1.0 - 1.5 * occ / span / 2.5, 0.0, 1.0);
}
uniform vec3 uCam;
uniform mat4 uMVP;
uniform float uPixel;
in vec3 vLocal;
out vec4 outColor;
void main() {
  vec3 ro = uCam, rd = normalize(vLocal - uCam);
  vec3 inv = 1.0 / rd;
  vec3 ta = (BMIN - 0.02 - ro) * inv, tb = (BMAX + 0.02 - ro) * inv;
  vec3 t0 = min(ta, tb), t1 = max(ta, tb);
  float tn = max(max(t0.x, t0.y), max(t0.z, 0.0)), tf = min(min(t1.x, t1.y), t1.z);
  if (tn > tf) discard;
  float size = length(BMAX - BMIN), t = tn;
  bool hit = false;
  for (int i = 0; i < 192; ++i) {
    float d = sdfStack(ro + t * rd);
    if (d < max(1e-4 * size, uPixel * t)) { hit = true; break; }
    t += max(d, 2e-4 * size);
    if (t > tf) break;
  }
  if (!hit) discard;
  vec3 p = ro + t * rd;
  vec3 n = normalStack(p, max(1e-4, 0.5 * uPixel * t));
  float ao = occlusionStack(p, n, 0.01 * size);
  float diff = max(0.0, dot(n, normalize(vec3(0.5, 0.8, 0.6))));
  vec3 col = vec3(0.42, 0.62, 0.30) * (0.25 * (0.5 + 0.5 * n.y) * ao + 0.85 * diff * (0.4 + 0.6 * ao));
  if (abs(p.y - MARKER) < 0.004 * size) col = vec3(0.9, 0.2, 0.2);
  vec4 clip = uMVP * vec4(p, 1.0);
  gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
  outColor = vec4(pow(clamp(col, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}`;
}

async function loadVolume(name) {
  const { volume, glsl } = await getJSON('/api/volume?name=' + enc(name));
  const nums = (re) => { const m = glsl.match(re); return m ? m.slice(1, 4).map(Number) : [0, 0, 0]; };
  const bmin = nums(/const vec3 BMIN = vec3\(([^,]+), ([^,]+), ([^)]+)\)/);
  const bmax = nums(/const vec3 BMAX = vec3\(([^,]+), ([^,]+), ([^)]+)\)/);
  const fr = frameGroup(true);
  const size = bmax.map((v, i) => v - bmin[i] + 0.04);
  const box = new THREE.BoxGeometry(...size);
  box.translate(...bmin.map((v, i) => 0.5 * (v + bmax[i])));
  const mat = new THREE.ShaderMaterial({
    glslVersion: THREE.GLSL3,
    uniforms: { uCam: { value: new THREE.Vector3() }, uMVP: { value: new THREE.Matrix4() }, uPixel: { value: 0.002 } },
    vertexShader: 'out vec3 vLocal;\nvoid main() { vLocal = position; gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0); }',
    fragmentShader: volumeShader(glsl),
    side: THREE.BackSide,
  });
  const mesh = new THREE.Mesh(box, mat);
  mesh.onBeforeRender = (r, s, cam) => {
    const inv = new THREE.Matrix4().copy(mesh.matrixWorld).invert();
    mat.uniforms.uCam.value.copy(cam.position).applyMatrix4(inv);
    mat.uniforms.uMVP.value.multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse).multiply(mesh.matrixWorld);
    mat.uniforms.uPixel.value = 2 * Math.tan(THREE.MathUtils.degToRad(cam.fov) / 2) / Math.max(1, renderer.domElement.height);
  };
  fr.inner.add(mesh);
  // The cylinder stack: each primitive's eccentric circle (centre (right - left) / 2 on X,
  // radius (right + left) / 2) over [y0, y1], as in include/treerecon/sdf/volume.h.
  const stack = new THREE.Group();
  const wire = new THREE.LineBasicMaterial({ color: 0x3060c0 });
  for (const p of volume.primitives) {
    const a = 0.5 * (p.right + p.left), c = 0.5 * (p.right - p.left), h = p.y1 - p.y0;
    let g;
    if (volume.primitive === 'sphere') g = new THREE.SphereGeometry(a, 16, 8);
    else if (volume.primitive === 'box') g = new THREE.BoxGeometry(2 * a, h, 2 * a);
    else g = new THREE.CylinderGeometry(a, a, h, 24, 1, true);
    const e = new THREE.LineSegments(new THREE.EdgesGeometry(g, 1), wire);
    e.position.set(c, 0.5 * (p.y0 + p.y1), 0);
    stack.add(e);
  }
  fr.inner.add(stack);
  // Axis (Y), root (origin) and marker (top of the root, where the trunk meets the crown).
  const axis = new THREE.Group();
  const top = bmax[1];
  axis.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(0, 0, 0), new THREE.Vector3(0, top, 0)]),
    new THREE.LineBasicMaterial({ color: 0xd02020 })));
  const dot = new THREE.Mesh(new THREE.SphereGeometry(0.02 * top, 12, 8), new THREE.MeshBasicMaterial({ color: 0x202020 }));
  axis.add(dot);
  const ring = new THREE.Mesh(new THREE.TorusGeometry(Math.max(0.05, volume.trunk_radius * 1.5), 0.005 * top, 6, 32),
    new THREE.MeshBasicMaterial({ color: 0xd02020 }));
  ring.rotation.x = Math.PI / 2;
  ring.position.y = volume.marker[1];
  axis.add(ring);
  fr.inner.add(axis);
  state.volumes[name] = { volume, group: fr.outer, ray: mesh, stack, axis, bmin, bmax };
  updateVolumeLayers();
  placeSideBySide();
  drawPhotos();
}
function updateVolumeLayers() {
  for (const v of Object.values(state.volumes)) {
    v.ray.visible = $('layer-volume').checked;
    v.stack.visible = $('layer-stack').checked;
    v.axis.visible = $('layer-axis').checked;
  }
  redraw();
}

// ---------------------------------------------------------------- photos and masks
function drawPhotos() {
  const box = $('photos');
  box.textContent = '';
  for (const f of state.files.filter((x) => x.kind === 'image')) {
    const fig = document.createElement('figure');
    const img = document.createElement('img');
    img.src = '/api/raw?name=' + enc(f.name);
    img.alt = f.name;
    const cap = document.createElement('figcaption');
    cap.textContent = f.name;
    fig.append(img, cap);
    // The axis, root and marker of a volume built from this image (or its mask).
    const stem = f.name.replace(/_mask\.png$/, '').replace(/\.[^.]+$/, '');
    const vol = Object.entries(state.volumes).find(([vn, v]) =>
      v.volume.source && (v.volume.source.path === f.name || vn.replace(/_volume\.json$/, '') === stem));
    if (vol) {
      const s = vol[1].volume.source;
      const cv = document.createElement('canvas');
      img.onload = () => {
        cv.width = img.naturalWidth; cv.height = img.naturalHeight;
        cv.style.height = img.clientHeight + 'px';
        const g = cv.getContext('2d');
        const k = img.naturalWidth / Math.max(1, s.width || img.naturalWidth);
        g.lineWidth = Math.max(2, cv.width / 150);
        g.strokeStyle = '#e02020';
        g.beginPath(); g.moveTo(s.axis_px * k, 0); g.lineTo(s.axis_px * k, s.root_row_px * k); g.stroke();
        g.strokeStyle = '#2040e0';
        g.beginPath(); g.moveTo(0, s.marker_row_px * k); g.lineTo(cv.width, s.marker_row_px * k); g.stroke();
        g.fillStyle = '#111';
        g.beginPath(); g.arc(s.axis_px * k, s.root_row_px * k, 3 * g.lineWidth, 0, 7); g.fill();
      };
      fig.append(cv);
      cap.textContent += ' (axis red, marker blue, root black)';
    }
    box.append(fig);
  }
}

// ---------------------------------------------------------------- skeletons and editing
const nodeMat = new THREE.PointsMaterial({ size: 7, sizeAttenuation: false, vertexColors: true, depthTest: false });
const selMat = new THREE.PointsMaterial({ size: 13, sizeAttenuation: false, color: 0xff2060, depthTest: false });
const edgeMat = new THREE.LineBasicMaterial({ vertexColors: true });
const tubeMat = new THREE.MeshStandardMaterial({ color: 0x8a6a4a, transparent: true, opacity: 0.55, roughness: 0.9 });
const unitCylinder = new THREE.CylinderGeometry(1, 1, 1, 10, 1, true).translate(0, 0.5, 0).rotateX(Math.PI / 2);

function nodeMap(draft) {
  const m = new Map();
  for (const n of draft.nodes) m.set(n.id, { ...n, children: [] });
  for (const n of m.values()) if (n.parent >= 0 && m.has(n.parent)) m.get(n.parent).children.push(n.id);
  return m;
}
function local(p) { const o = sceneOrigin(); return new THREE.Vector3(p[0] - o[0], p[1] - o[1], p[2] - o[2]); }

function drawSkeleton(sk) {
  const { draft } = sk;
  if (!sk.frame) sk.frame = frameGroup(draft.up === 'y');
  const g = sk.frame.inner;
  // Undo the outer shift here: positions below are made relative to the scene origin already.
  sk.frame.outer.position.set(0, 0, 0);
  g.clear();
  const m = nodeMap(draft);
  sk.map = m;
  // The main tree (reachable from the root) is brown; floating parts after a split orange.
  const main = new Set();
  const stack = draft.root >= 0 && m.has(draft.root) ? [draft.root] : [];
  while (stack.length) { const id = stack.pop(); main.add(id); stack.push(...m.get(id).children); }
  const ids = [...m.keys()];
  const pos = new Float32Array(3 * ids.length), col = new Float32Array(3 * ids.length);
  sk.index = new Map();
  ids.forEach((id, i) => {
    const v = local(m.get(id).p);
    pos.set([v.x, v.y, v.z], 3 * i);
    col.set(main.has(id) ? [0.35, 0.2, 0.08] : [1.0, 0.55, 0.0], 3 * i);
    sk.index.set(id, i);
  });
  const ng = new THREE.BufferGeometry();
  ng.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  ng.setAttribute('color', new THREE.BufferAttribute(col, 3));
  sk.nodes = new THREE.Points(ng, nodeMat);
  sk.nodes.renderOrder = 2;
  const epos = [], ecol = [];
  let tubes = 0;
  for (const n of m.values()) if (n.parent >= 0 && m.has(n.parent)) tubes++;
  const tube = new THREE.InstancedMesh(unitCylinder, tubeMat, Math.max(1, tubes));
  tube.count = tubes;
  let k = 0;
  const mtx = new THREE.Matrix4(), q = new THREE.Quaternion(), zAxis = new THREE.Vector3(0, 0, 1);
  for (const n of m.values()) {
    if (n.parent < 0 || !m.has(n.parent)) continue;
    const a = local(m.get(n.parent).p), b = local(n.p);
    epos.push(a.x, a.y, a.z, b.x, b.y, b.z);
    const c = main.has(n.id) ? [0.25, 0.15, 0.05] : [1.0, 0.55, 0.0];
    ecol.push(...c, ...c);
    const d = b.clone().sub(a), len = d.length();
    const r = Math.max(1e-4, 0.5 * (n.r + m.get(n.parent).r));
    q.setFromUnitVectors(zAxis, len > 0 ? d.clone().divideScalar(len) : zAxis);
    mtx.compose(a, q, new THREE.Vector3(r, r, len));
    tube.setMatrixAt(k++, mtx);
  }
  const eg = new THREE.BufferGeometry();
  eg.setAttribute('position', new THREE.Float32BufferAttribute(epos, 3));
  eg.setAttribute('color', new THREE.Float32BufferAttribute(ecol, 3));
  sk.edges = new THREE.LineSegments(eg, edgeMat);
  sk.tubes = tube;
  sk.sel = new THREE.Points(new THREE.BufferGeometry(), selMat);
  sk.sel.renderOrder = 3;
  g.add(sk.edges, sk.tubes, sk.nodes, sk.sel);
  updateSkeletonLayers();
  drawSelection();
}
function updateSkeletonLayers() {
  for (const sk of Object.values(state.skeletons)) {
    if (!sk.nodes) continue;
    sk.nodes.visible = $('layer-nodes').checked;
    sk.edges.visible = $('layer-edges').checked;
    sk.tubes.visible = $('layer-radius').checked;
  }
  redraw();
}
function drawSelection() {
  const sk = state.edit;
  if (!sk || !sk.sel) return;
  const pts = sk.selection.filter((id) => sk.map.has(id)).map((id) => local(sk.map.get(id).p));
  sk.sel.geometry.setFromPoints(pts);
  const names = sk.selection.map((id) => {
    const n = sk.map.get(id);
    if (!n) return `${id}`;
    const deg = n.children.length + (n.parent >= 0 ? 1 : 0);
    return `${id} (${deg <= 1 ? 'end point' : deg === 2 ? 'on a curve' : 'junction'}, r ${n.r.toFixed(3)} m)`;
  });
  $('selection').textContent = names.length ? 'selected: ' + names.join(', ') : 'no node selected';
  redraw();
}
function drawEditList() {
  const sk = state.edit;
  const ol = $('edit-list');
  ol.textContent = '';
  if (!sk) return;
  const fmt = (e) => JSON.stringify(e).replace(/(\d+\.\d{3})\d+/g, '$1');
  for (const e of sk.edits) { const li = document.createElement('li'); li.textContent = fmt(e); ol.append(li); }
  for (const e of [...sk.redo].reverse()) { const li = document.createElement('li'); li.className = 'undone'; li.textContent = fmt(e); ol.append(li); }
}

async function loadSkeleton(name) {
  const draft = await getJSON('/api/skeleton?name=' + enc(name));
  if (!state.origin && draft.nodes.length) {
    // No cloud: centre on the root, so float positions keep precision for georeferenced data.
    const r = draft.nodes.find((n) => n.id === draft.root) || draft.nodes[0];
    state.origin = r.p.slice();
  }
  const sk = { name, draft, base: draft, edits: [], redo: [], selection: [] };
  state.skeletons[name] = sk;
  drawSkeleton(sk);
  const opt = document.createElement('option');
  opt.value = opt.textContent = name;
  $('edit-skeleton').append(opt);
  if (!state.edit) selectEditSkeleton(name);
}
function selectEditSkeleton(name) {
  state.edit = state.skeletons[name] || null;
  $('edit-skeleton').value = name;
  if (state.edit) $('save-name').value = name.replace(/\.(json|ply)$/, '') + '_edited.json';
  drawEditList();
  drawSelection();
}

// Edits run one after another (the server applies the whole script each time).
let queue = Promise.resolve();
const enqueue = (f) => (queue = queue.then(f).catch((e) => status(e.message, true)));

async function refreshDraft(sk) {
  const r = await postJSON('/api/edit', { skeleton: sk.name, edits: { edits: sk.edits } });
  sk.draft = r.draft;
  drawSkeleton(sk);
  drawEditList();
}
function commit(op, after) {
  return enqueue(async () => {
    const sk = state.edit;
    if (!sk) throw new Error('no skeleton to edit');
    sk.edits.push(op);
    try {
      await refreshDraft(sk);
    } catch (e) {
      sk.edits.pop();
      drawSkeleton(sk);  // drop any preview of the refused edit
      throw new Error(e.message.replace(/^edits: /, ''));
    }
    sk.redo = [];
    drawEditList();
    if (after) after(sk);
    sk.selection = sk.selection.filter((id) => sk.map.has(id));
    drawSelection();
    status(`${op.op} applied (${sk.edits.length} edits)`);
  });
}
function undo() {
  return enqueue(async () => {
    const sk = state.edit;
    if (!sk || !sk.edits.length) return;
    sk.redo.push(sk.edits.pop());
    await refreshDraft(sk);
    sk.selection = sk.selection.filter((id) => sk.map.has(id));
    drawSelection();
    status(`undo (${sk.edits.length} edits)`);
  });
}
function redo() {
  return enqueue(async () => {
    const sk = state.edit;
    if (!sk || !sk.redo.length) return;
    sk.edits.push(sk.redo.pop());
    await refreshDraft(sk);
    drawSelection();
    status(`redo (${sk.edits.length} edits)`);
  });
}
function save() {
  return enqueue(async () => {
    const sk = state.edit;
    if (!sk) throw new Error('no skeleton to save');
    const r = await postJSON('/api/save', { skeleton: sk.name, edits: { edits: sk.edits }, output: $('save-name').value });
    status(`saved ${r.script} and ${r.skeleton} (${r.nodes} nodes)`);
    await refreshFiles();
    return r;
  });
}

const need = (sk, k) => {
  if (sk.selection.length < k) throw new Error(k === 1 ? 'select a node first (click it)' : 'select two end points (click, Shift+click)');
  return sk.selection;
};
const opSplit = () => { const sk = state.edit; if (!sk) return; const [n] = need(sk, 1); return commit({ op: 'split', node: n }); };
const opTrim = () => { const sk = state.edit; if (!sk) return; const [n] = need(sk, 1); return commit({ op: 'trim', node: n }); };
const opDelete = () => { const sk = state.edit; if (!sk) return; const [n] = need(sk, 1); return commit({ op: 'delete', node: n }, (s) => { s.selection = []; }); };
const opConnect = () => { const sk = state.edit; if (!sk) return; const [a, b] = need(sk, 2); return commit({ op: 'connect', a, b }); };
function extendTo(id, to) {
  const sk = state.edit;
  const newId = sk.draft.next_id;
  return commit({ op: 'extend', node: id, points: [to] }, (s) => { s.selection = [newId]; });
}
function opExtendStep() {
  const sk = state.edit;
  if (!sk) return;
  const id = need(sk, 1)[sk.selection.length - 1];
  const n = sk.map.get(id);
  const other = n.parent >= 0 ? sk.map.get(n.parent) : n.children.length === 1 ? sk.map.get(n.children[0]) : null;
  if (!other) throw new Error(`node ${id} is not an end point`);
  const d = n.p.map((v, i) => v - other.p[i]);
  return extendTo(id, n.p.map((v, i) => v + d[i]));
}

// --- picking: the node nearest the pointer on screen (within 12 px), nearest to the camera on ties
// Camera and group matrices are otherwise refreshed only when a frame is rendered.
function syncMatrices() {
  camera.updateMatrixWorld();
  scene.updateMatrixWorld();
}
function screenOf(sk, id) {
  const v = local(sk.map.get(id).p);
  sk.frame.inner.localToWorld(v);
  v.project(camera);
  const rect = renderer.domElement.getBoundingClientRect();
  return { x: rect.left + (v.x + 1) / 2 * rect.width, y: rect.top + (1 - v.y) / 2 * rect.height, z: v.z };
}
function pickNode(cx, cy) {
  const sk = state.edit;
  if (!sk || !sk.map || !$('layer-nodes').checked) return null;
  syncMatrices();
  let best = null, bestD = 12 * 12, bestZ = Infinity;
  for (const id of sk.map.keys()) {
    const s = screenOf(sk, id);
    if (s.z < -1 || s.z > 1) continue;
    const d = (s.x - cx) ** 2 + (s.y - cy) ** 2;
    if (d < bestD - 1e-6 || (Math.abs(d - bestD) < 1e-6 && s.z < bestZ)) { best = id; bestD = d; bestZ = s.z; }
  }
  return best;
}
// The pointer's ray hits the plane through `p` (data coordinates) facing the camera.
function pointerOnPlane(sk, p, cx, cy) {
  syncMatrices();
  const rect = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2((cx - rect.left) / rect.width * 2 - 1, -((cy - rect.top) / rect.height) * 2 + 1);
  const ray = new THREE.Raycaster();
  ray.setFromCamera(ndc, camera);
  const w = sk.frame.inner.localToWorld(local(p));
  const normal = camera.getWorldDirection(new THREE.Vector3());
  const plane = new THREE.Plane().setFromNormalAndCoplanarPoint(normal, w);
  const hit = ray.ray.intersectPlane(plane, new THREE.Vector3());
  if (!hit) return null;
  sk.frame.inner.worldToLocal(hit);
  const o = sceneOrigin();
  return [hit.x + o[0], hit.y + o[1], hit.z + o[2]];
}

let drag = null, press = null;
const canvas = renderer.domElement;
canvas.tabIndex = 0;
// Registered before OrbitControls, so an edit gesture can stop the camera from moving.
canvas.addEventListener('pointerdown', (ev) => {
  if (ev.button !== 0) return;
  const sk = state.edit;
  const id = pickNode(ev.clientX, ev.clientY);
  if ((ev.ctrlKey || ev.metaKey) && id !== null && sk) {
    drag = { id, bend: ev.shiftKey, from: sk.map.get(id).p.slice(), to: null, pointer: ev.pointerId };
    sk.selection = [id];
    drawSelection();
    canvas.setPointerCapture(ev.pointerId);
    ev.stopImmediatePropagation();
    ev.preventDefault();
    return;
  }
  if (ev.altKey && sk) {
    ev.stopImmediatePropagation();
    ev.preventDefault();
    const end = sk.selection[sk.selection.length - 1];
    if (end === undefined) { status('extend: select an end point first', true); return; }
    const to = pointerOnPlane(sk, sk.map.get(end).p, ev.clientX, ev.clientY);
    if (to) extendTo(end, to);
    return;
  }
  press = { x: ev.clientX, y: ev.clientY, id, shift: ev.shiftKey };
});
canvas.addEventListener('pointermove', (ev) => {
  if (!drag) return;
  const sk = state.edit;
  const to = pointerOnPlane(sk, drag.from, ev.clientX, ev.clientY);
  if (!to) return;
  drag.to = to;
  // Preview: move the node (and its selection mark) until the edit is applied on release.
  const i = sk.index.get(drag.id);
  const v = local(to);
  const attr = sk.nodes.geometry.getAttribute('position');
  attr.setXYZ(i, v.x, v.y, v.z);
  attr.needsUpdate = true;
  sk.sel.geometry.setFromPoints([v]);
  redraw();
});
canvas.addEventListener('pointerup', (ev) => {
  if (drag) {
    const d = drag;
    drag = null;
    canvas.releasePointerCapture(d.pointer);
    if (!d.to) return;
    if (d.bend) commit({ op: 'bend', node: d.id, to: d.to, falloff: +$('falloff').value });
    else commit({ op: 'drag', node: d.id, to: d.to });
    return;
  }
  if (press && Math.hypot(ev.clientX - press.x, ev.clientY - press.y) < 4) {
    const sk = state.edit;
    if (sk) {
      if (press.id === null) { if (!press.shift) sk.selection = []; }
      else if (press.shift) sk.selection = [...sk.selection.filter((x) => x !== press.id), press.id].slice(-2);
      else sk.selection = [press.id];
      drawSelection();
    }
  }
  press = null;
});

const controls = new OrbitControls(camera, canvas);
controls.enableDamping = false;
controls.addEventListener('change', redraw);
controls.addEventListener('start', () => { state.interacting = true; applyBudget(); });
controls.addEventListener('end', () => { state.interacting = false; applyBudget(); });

window.addEventListener('keydown', (ev) => {
  if (maskKey(ev)) return;
  const k = ev.key.toLowerCase();
  const ctrl = ev.ctrlKey || ev.metaKey;
  const run = (f) => { ev.preventDefault(); try { f(); } catch (e) { status(e.message, true); } };
  if (ctrl && k === 's') return run(save);  // also from the name field
  if (ev.target.closest && ev.target.closest('input, select, textarea')) return;
  if (ctrl && k === 'z' && !ev.shiftKey) return run(undo);
  if (ctrl && (k === 'y' || (k === 'z' && ev.shiftKey))) return run(redo);
  if (ctrl && k === 's') return run(save);
  if (ctrl || ev.altKey) return;
  if (k === 'c') return run(opConnect);
  if (k === 'e') return run(opExtendStep);
  if (k === 's') return run(opSplit);
  if (k === 't') return run(opTrim);
  if (k === 'delete' || k === 'backspace') return run(opDelete);
  if (k === 'escape') return run(() => { if (state.edit) { state.edit.selection = []; drawSelection(); } });
  if (k === 'f') return run(frameAll);
  if (k === 'h' || k === '?') return run(() => { $('help').hidden = !$('help').hidden; });
  if (k === 'm') return run(() => { showMaskView(!maskVisible()); if (maskVisible() && !mt.img && $('mask-photo').value) reportErrors(openMaskTool($('mask-photo').value)); });
  if (k === '[' || k === ']') return run(() => { const f = $('falloff'); f.value = (+f.value * (k === ']' ? 1.25 : 0.8)).toFixed(3); status(`bend falloff ${f.value} m`); });
});

function frameAll() {
  const box = new THREE.Box3();
  scene.updateMatrixWorld(true);
  for (const c of Object.values(state.clouds)) box.union(c.points.geometry.boundingBox.clone().applyMatrix4(c.points.matrixWorld));
  for (const sk of Object.values(state.skeletons)) if (sk.nodes) { sk.nodes.geometry.computeBoundingBox(); box.union(sk.nodes.geometry.boundingBox.clone().applyMatrix4(sk.nodes.matrixWorld)); }
  for (const m of Object.values(state.meshes)) box.union(new THREE.Box3().setFromObject(m.group));
  for (const v of Object.values(state.volumes)) box.union(new THREE.Box3().setFromObject(v.ray));
  if (box.isEmpty()) return;
  const centre = box.getCenter(new THREE.Vector3()), radius = Math.max(0.1, box.getSize(new THREE.Vector3()).length() / 2);
  const dist = radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  controls.target.copy(centre);
  camera.position.copy(centre).add(new THREE.Vector3(0, -1, 0.35).normalize().multiplyScalar(dist));
  camera.near = Math.max(0.001, dist / 1000);
  camera.far = dist * 20;
  camera.updateProjectionMatrix();
  controls.update();
  redraw();
}

// ---------------------------------------------------------------- files, runs and panels
function fillSelect(sel, names) {
  const keep = sel.value;
  sel.textContent = '';
  for (const n of names) { const o = document.createElement('option'); o.value = o.textContent = n; sel.append(o); }
  if (names.includes(keep)) sel.value = keep;
}
const loaders = { cloud: loadCloud, skeleton: loadSkeleton, mesh: loadMesh, volume: loadVolume };
const loaded = new Set();
function layerOf(f) {
  return { cloud: state.clouds, skeleton: state.skeletons, mesh: state.meshes, volume: state.volumes }[f.kind]?.[f.name];
}
async function refreshFiles() {
  const j = await getJSON('/api/files');
  state.files = j.files;
  state.maskPhoto = j.mask_photo;
  state.outputDir = j.output_dir;
  $('upload-limit').textContent = (j.max_upload_bytes / 1048576).toFixed(0) + ' MiB';
  $('grow').disabled = !j.grow;
  const box = $('files');
  box.textContent = '';
  for (const f of j.files) {
    const row = document.createElement('div');
    const cb = document.createElement('input');
    cb.type = 'checkbox';
    cb.checked = true;
    cb.disabled = !loaders[f.kind];
    cb.onchange = () => {
      const l = layerOf(f);
      const obj = l && (l.group || (l.frame && l.frame.outer));
      if (obj) { obj.visible = cb.checked; redraw(); }
    };
    const kind = document.createElement('span');
    kind.className = 'kind';
    kind.textContent = f.kind;
    const a = document.createElement('a');
    a.href = '/api/raw?name=' + enc(f.name);
    a.textContent = f.name;
    a.target = '_blank';
    if (f.written) a.className = 'written';
    row.append(cb, kind, a);
    if (f.kind === 'image') {
      const b = document.createElement('button');
      b.textContent = 'mask';
      b.title = 'open in the mask tool';
      b.onclick = () => reportErrors(openMaskTool(f.name));
      row.append(b);
    }
    box.append(row);
  }
  fillSelect($('scan-cloud'), j.files.filter((f) => f.kind === 'cloud').map((f) => f.name));
  fillSelect($('mask-photo'), j.files.filter((f) => f.kind === 'image').map((f) => f.name));
  fillSelect($('grow-source'), j.files.filter((f) => f.kind === 'volume' || f.kind === 'image').map((f) => f.name));
  drawPhotos();
  drawTables();
  // Clouds first: the first cloud's origin is the scene origin.
  const order = ['cloud', 'volume', 'mesh', 'skeleton'];
  for (const kind of order) {
    for (const f of j.files.filter((x) => x.kind === kind && !loaded.has(x.name))) {
      loaded.add(f.name);
      try { await loaders[kind](f.name); } catch (e) { status(`${f.name}: ${e.message}`, true); }
    }
  }
}
async function drawTables() {
  const box = $('tables');
  box.textContent = '';
  for (const f of state.files.filter((x) => x.kind === 'table')) {
    const t = await getJSON('/api/table?name=' + enc(f.name));
    const h = document.createElement('div');
    h.textContent = `${f.name}: ${t.total_rows} rows`;
    const wrap = document.createElement('div');
    wrap.className = 'scroll';
    const table = document.createElement('table');
    const tr = document.createElement('tr');
    for (const c of t.columns) { const th = document.createElement('th'); th.textContent = c; tr.append(th); }
    table.append(tr);
    for (const r of t.rows.slice(0, 200)) {
      const row = document.createElement('tr');
      for (const c of r) { const td = document.createElement('td'); td.textContent = c; row.append(td); }
      table.append(row);
    }
    wrap.append(table);
    box.append(h, wrap);
  }
}
function drawReport(report) {
  const box = $('report');
  box.textContent = '';
  if (!report || !report.metrics) return;
  const table = document.createElement('table');
  const add = (k, v) => { const tr = document.createElement('tr'); const a = document.createElement('td'); const b = document.createElement('td'); a.textContent = k; b.textContent = v; tr.append(a, b); table.append(tr); };
  const flat = (o, pre) => {
    for (const [k, v] of Object.entries(o)) {
      if (v && typeof v === 'object' && !Array.isArray(v)) flat(v, pre + k + '/');
      else add(pre + k, typeof v === 'number' ? +v.toPrecision(6) : JSON.stringify(v));
    }
  };
  flat(report.metrics, '');
  for (const s of report.stages || []) add('seconds/' + s.name, s.seconds.toFixed(3));
  box.append(table);
}

let jobPoll = null;
async function runTask(body) {
  const { job } = await postJSON('/api/run', body);
  $('job-text').textContent = `${body.task}: started`;
  return new Promise((resolve) => {
    clearInterval(jobPoll);
    jobPoll = setInterval(async () => {
      let j;
      try { j = await getJSON('/api/job?id=' + job); } catch (e) { return; }
      $('job-progress').value = j.total ? j.done / j.total : (j.state === 'running' ? 0 : 1);
      $('job-text').textContent = `${j.task} ${j.state}: ${j.step} ${j.seconds.toFixed(1)} s ${j.error || ''}`;
      if (j.state === 'running') return;
      clearInterval(jobPoll);
      drawReport(j.report);
      if (j.state === 'failed') status(`${j.task} failed: ${j.error}`, true);
      else status(`${j.task} done: ${j.outputs.join(', ')}`);
      if (j.task === 'grow') j.outputs.filter((n) => n.endsWith('.glb')).forEach((n) => state.grown.add(n));
      await refreshFiles();
      resolve(j);
    }, 250);
  });
}
const numOrNull = (id) => ($(id).value === '' ? null : +$(id).value);
const uniqueName = (base, ext) => `${base}_${new Date().toISOString().replace(/[-:T]/g, '').slice(0, 14)}${ext}`;
$('run-clean').onclick = () => {
  const input = $('scan-cloud').value;
  if (!input) return status('no cloud to clean', true);
  runTask({ task: 'clean', input, output: uniqueName(input.replace(/\.[^.]+$/, '') + '_clean', '.ply'),
    sor_k: numOrNull('sor-k'), sor_std: numOrNull('sor-std'), ground: $('ground').value, voxel: numOrNull('voxel'),
    min_cluster: numOrNull('min-cluster') }).catch((e) => status(e.message, true));
};
$('run-skeleton').onclick = () => {
  const input = $('scan-cloud').value;
  if (!input) return status('no cloud to skeletonize', true);
  runTask({ task: 'skeleton', input, output: uniqueName(input.replace(/\.[^.]+$/, '') + '_skeleton', '.json'),
    method: $('method').value, spacing: numOrNull('spacing') || 0, samples: numOrNull('samples') || 0, seed: numOrNull('sk-seed') || 1 })
    .catch((e) => status(e.message, true));
};
$('grow').onclick = () => {
  const input = $('grow-source').value;
  if (!input) return status('no volume, photo or mask to grow from', true);
  const species = $('species').value, season = $('season').value, seed = +$('seed').value;
  if (maskVisible()) showMaskView(false);  // the tree appears in the 3D view
  // Regrowing replaces the previous grown tree in the view.
  for (const n of state.grown) { const m = state.meshes[n]; if (m) { scene.remove(m.group); delete state.meshes[n]; } }
  runTask({ task: 'grow', input, species, season, seed, height: +$('height').value,
    output: uniqueName(`${input.replace(/\.[^.]+$/, '')}_${species}_${season}_${seed}`, '.glb') }).catch((e) => status(e.message, true));
};

// Layer controls.
$('layer-cloud').onchange = () => { Object.values(state.clouds).forEach((c) => { c.points.visible = $('layer-cloud').checked; }); redraw(); };
$('cloud-colour').onchange = () => { state.colourMode = $('cloud-colour').value; Object.keys(state.clouds).forEach(colourCloud); };
$('point-size').oninput = () => { Object.values(state.clouds).forEach((c) => { c.points.material.size = +$('point-size').value; }); redraw(); };
$('budget').onchange = () => { state.budget = +$('budget').value; applyBudget(); };
['layer-nodes', 'layer-edges', 'layer-radius'].forEach((id) => { $(id).onchange = updateSkeletonLayers; });
['layer-bark', 'layer-leaves'].forEach((id) => { $(id).onchange = updateMeshLayers; });
['layer-volume', 'layer-stack', 'layer-axis'].forEach((id) => { $(id).onchange = updateVolumeLayers; });
$('edit-skeleton').onchange = () => selectEditSkeleton($('edit-skeleton').value);
$('undo').onclick = undo;
$('redo').onclick = redo;
const safe = (f) => () => { try { f(); } catch (e) { status(e.message, true); } };
$('op-connect').onclick = safe(opConnect);
$('op-extend').onclick = safe(opExtendStep);
$('op-split').onclick = safe(opSplit);
$('op-trim').onclick = safe(opTrim);
$('op-delete').onclick = safe(opDelete);
$('save').onclick = save;
$('help-toggle').onclick = () => { $('help').hidden = !$('help').hidden; };

// Uploads: drop files anywhere on the page.
document.body.addEventListener('dragover', (ev) => ev.preventDefault());
document.body.addEventListener('drop', async (ev) => {
  ev.preventDefault();
  let dropped = null;
  for (const file of ev.dataTransfer.files) {
    try {
      const r = await api('/api/upload?name=' + enc(file.name), { method: 'POST', body: file });
      const { name } = await r.json();
      status(`uploaded ${name}`);
      if (/\.(jpe?g|png)$/i.test(name)) dropped = name;
    } catch (e) { status(`${file.name}: ${e.message}`, true); }
  }
  await refreshFiles();
  // A photo dropped on the mask tool opens in it.
  if (dropped && maskVisible()) await openMaskTool(dropped);
});

// ---------------------------------------------------------------- mask tool
// A 2D editor for the silhouette the seed method starts from (docs/view.md, "Mask tool"): the
// server computes every mask (automatic, GrabCut from a box, refinement with strokes, strokes as
// painted) and answers a PNG; the page keeps the PNG (for undo and the next request) and its
// pixels (to draw the overlay). Coordinates sent are photo pixels.
const mt = {
  photo: null, img: null, w: 0, h: 0,
  mask: null, bits: null,  // base64 PNG from the server, and its pixels (1 = tree)
  strokes: [],             // [{mode: 'add'|'remove', radius, points: [[x, y], ...]}] since the last box/auto/clear
  undo: [], redo: [],      // [{mask, strokes}] before each change / undone
  tool: 'box', scale: 1, ox: 0, oy: 0,
  drag: null, pan: null, pointer: null, busy: null, saved: null,
};
const kMaskUndoDepth = 50;
const kMinBoxPx = 8;  // the server's GrabCut needs at least 8 x 8 pixels
const maskCanvas = $('mask-canvas');
const maskCtx = maskCanvas.getContext('2d');
const overlay = document.createElement('canvas');

function maskVisible() { return !$('mask-view').hidden; }
function showMaskView(on) {
  $('mask-view').hidden = !on;
  $('mask-toggle').textContent = on ? '3D view' : 'show';
  if (on) { resizeMask(); } else { resize(); }
}
function resizeMask() {
  maskCanvas.width = view.clientWidth;
  maskCanvas.height = view.clientHeight;
  drawMask();
}
window.addEventListener('resize', () => { if (maskVisible()) resizeMask(); });
function fitPhoto() {
  if (!mt.img) return;
  const W = view.clientWidth, H = view.clientHeight, margin = 16;
  mt.scale = Math.min((W - 2 * margin) / mt.w, (H - 2 * margin) / mt.h);
  mt.ox = (W - mt.w * mt.scale) / 2;
  mt.oy = (H - mt.h * mt.scale) / 2;
  drawMask();
}
const toPhoto = (cx, cy) => [(cx - mt.ox) / mt.scale, (cy - mt.oy) / mt.scale];
const toCanvas = (x, y) => [mt.ox + x * mt.scale, mt.oy + y * mt.scale];

function maskInfo(extra = '') {
  const n = mt.bits ? mt.bits.reduce((s, v) => s + v, 0) : 0;
  $('mask-info').textContent = mt.photo
    ? `${mt.photo} ${mt.w} x ${mt.h}: mask ${n} px (${(100 * n / (mt.w * mt.h)).toFixed(1)} %), ${mt.strokes.length} strokes${extra ? '; ' + extra : ''}`
    : 'no photo open';
}

// The overlay at photo size: the mask in translucent magenta, its outline in yellow.
function buildOverlay() {
  overlay.width = mt.w; overlay.height = mt.h;
  const g = overlay.getContext('2d');
  const id = g.createImageData(mt.w, mt.h);
  const d = id.data, b = mt.bits, w = mt.w, h = mt.h;
  if (b) {
    for (let y = 0; y < h; ++y) for (let x = 0; x < w; ++x) {
      const i = y * w + x;
      if (!b[i]) continue;
      const edge = x === 0 || y === 0 || x === w - 1 || y === h - 1 || !b[i - 1] || !b[i + 1] || !b[i - w] || !b[i + w];
      const o = 4 * i;
      if (edge) { d[o] = 255; d[o + 1] = 230; d[o + 2] = 0; d[o + 3] = 255; }
      else { d[o] = 255; d[o + 1] = 0; d[o + 2] = 200; d[o + 3] = 95; }
    }
  }
  g.putImageData(id, 0, 0);
}

function drawMask() {
  const g = maskCtx;
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.clearRect(0, 0, maskCanvas.width, maskCanvas.height);
  if (!mt.img) {
    g.fillStyle = '#ccd'; g.font = '14px system-ui';
    g.fillText('Mask tool: choose a photo in the panel (or drop one on the page)', 20, 30);
    return;
  }
  g.setTransform(mt.scale, 0, 0, mt.scale, mt.ox, mt.oy);
  g.imageSmoothingEnabled = mt.scale < 1;
  g.drawImage(mt.img, 0, 0);
  g.imageSmoothingEnabled = false;
  g.drawImage(overlay, 0, 0);
  g.lineCap = 'round'; g.lineJoin = 'round';
  const strokes = mt.drag && mt.drag.stroke ? [...mt.strokes, mt.drag.stroke] : mt.strokes;
  for (const s of strokes) {
    g.strokeStyle = s.mode === 'add' ? 'rgba(40, 220, 60, 0.55)' : 'rgba(240, 40, 40, 0.55)';
    g.fillStyle = g.strokeStyle;
    g.lineWidth = 2 * s.radius;
    if (s.points.length === 1) {
      g.beginPath(); g.arc(s.points[0][0], s.points[0][1], s.radius, 0, 7); g.fill();
    } else {
      g.beginPath();
      g.moveTo(s.points[0][0], s.points[0][1]);
      for (const p of s.points.slice(1)) g.lineTo(p[0], p[1]);
      g.stroke();
    }
  }
  g.setTransform(1, 0, 0, 1, 0, 0);
  if (mt.drag && mt.drag.box) {
    const [a, b] = [toCanvas(...mt.drag.box[0]), toCanvas(...mt.drag.box[1])];
    g.setLineDash([6, 4]); g.strokeStyle = '#fff'; g.lineWidth = 2;
    g.strokeRect(Math.min(a[0], b[0]), Math.min(a[1], b[1]), Math.abs(b[0] - a[0]), Math.abs(b[1] - a[1]));
    g.setLineDash([]);
  }
  if (mt.pointer && mt.tool !== 'box') {
    g.strokeStyle = mt.tool === 'add' ? '#3d3' : '#e33'; g.lineWidth = 1.5;
    g.beginPath(); g.arc(mt.pointer[0], mt.pointer[1], brushRadius() * mt.scale, 0, 7); g.stroke();
  }
  if (mt.busy) {
    g.fillStyle = 'rgba(0,0,0,0.55)'; g.fillRect(8, 8, 220, 24);
    g.fillStyle = '#fff'; g.font = '13px system-ui'; g.fillText(mt.busy.text, 16, 25);
  }
}

function brushRadius() { return +$('mask-brush').value; }
function setTool(tool) {
  mt.tool = tool;
  for (const b of document.querySelectorAll('#mask-panel .tools button[data-tool]')) b.classList.toggle('active', b.dataset.tool === tool);
  maskCanvas.style.cursor = tool === 'box' ? 'crosshair' : 'none';
  drawMask();
}
function setBrush(r) {
  const s = $('mask-brush');
  s.value = Math.round(Math.min(+s.max, Math.max(+s.min, r)));
  $('mask-brush-px').textContent = `${s.value} px`;
  drawMask();
}

async function setMask(b64) {
  mt.mask = b64;
  mt.bits = null;
  if (b64) {
    const img = new Image();
    img.src = 'data:image/png;base64,' + b64;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = mt.w; c.height = mt.h;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, mt.w, mt.h).data;
    mt.bits = new Uint8Array(mt.w * mt.h);
    for (let i = 0; i < mt.bits.length; ++i) mt.bits[i] = d[4 * i] > 127 ? 1 : 0;
  }
  buildOverlay();
  maskInfo();
  drawMask();
}
function pushUndo() {
  mt.undo.push({ mask: mt.mask, strokes: mt.strokes.slice() });
  if (mt.undo.length > kMaskUndoDepth) mt.undo.shift();
  mt.redo = [];
}
// Undo and redo wait for the request in flight (they go through the same queue).
const maskUndo = () => maskEnqueue(async () => {
  const u = mt.undo.pop();
  if (!u) return status('mask tool: nothing to undo');
  mt.redo.push({ mask: mt.mask, strokes: mt.strokes.slice() });
  mt.strokes = u.strokes;
  await setMask(u.mask);
});
const maskRedo = () => maskEnqueue(async () => {
  const r = mt.redo.pop();
  if (!r) return status('mask tool: nothing to redo');
  mt.undo.push({ mask: mt.mask, strokes: mt.strokes.slice() });
  mt.strokes = r.strokes;
  await setMask(r.mask);
});

async function blobToBase64(blob) {
  const url = await new Promise((resolve, reject) => {
    const r = new FileReader();
    r.onload = () => resolve(r.result);
    r.onerror = () => reject(r.error);
    r.readAsDataURL(blob);
  });
  return url.slice(url.indexOf(',') + 1);
}

// The photo as the server decodes it: browsers turn JPEGs by their EXIF orientation when
// drawing, and so does the server's decoder (it answers orientation 1); should a server answer
// another orientation, the page draws the turned image back into the server's pixel order
// (masks and coordinates are in that order). Orientations: 2 mirror, 3 half turn,
// 4 flip, 5 transpose, 6 quarter turn clockwise, 7 transverse, 8 quarter turn anticlockwise.
function unorient(shown, info) {
  const rw = info.width, rh = info.height, o = info.orientation || 1;
  const swap = o >= 5;
  if ((swap ? [rh, rw] : [rw, rh]).join() !== [shown.naturalWidth, shown.naturalHeight].join())
    throw new Error(`${info.photo}: the browser shows it ${shown.naturalWidth} x ${shown.naturalHeight}, the server reads ${rw} x ${rh}`);
  if (o === 1) return shown;
  const c = document.createElement('canvas');
  c.width = rw; c.height = rh;
  const g = c.getContext('2d');
  const m = { 2: [-1, 0, 0, 1, rw, 0], 3: [-1, 0, 0, -1, rw, rh], 4: [1, 0, 0, -1, 0, rh], 5: [0, 1, 1, 0, 0, 0],
    6: [0, -1, 1, 0, 0, rh], 7: [0, -1, -1, 0, rw, rh], 8: [0, 1, -1, 0, rw, 0] }[o];
  g.setTransform(...m);
  g.drawImage(shown, 0, 0);
  return c;
}

async function openMaskTool(name) {
  if (!name) return status('mask tool: no photo chosen', true);
  const shown = new Image();
  shown.src = '/api/raw?name=' + enc(name);
  try { await shown.decode(); } catch (e) { return status(`${name}: the browser cannot decode this image`, true); }
  const info = await postJSON('/api/mask/open', { photo: name });
  const img = unorient(shown, info);
  Object.assign(mt, { photo: name, img, w: info.width, h: info.height, mask: null, bits: null, strokes: [], undo: [], redo: [], saved: null });
  $('mask-photo').value = name;
  const stem = name.replace(/\.[^.]+$/, '');
  $('mask-name').value = `${stem}_mask.png`;
  $('mask-brush').max = Math.max(20, Math.round(Math.max(mt.w, mt.h) / 8));
  setBrush(Math.max(3, Math.round(Math.max(mt.w, mt.h) / 80)));
  showMaskView(true);
  fitPhoto();
  await setMask(null);
  // A mask saved before for this photo is the starting point.
  const prior = state.files.find((f) => f.name === `${stem}_mask.png` && f.name !== name);
  if (prior) {
    try {
      const b64 = await blobToBase64(await (await api('/api/raw?name=' + enc(prior.name))).blob());
      const probe = new Image();
      probe.src = 'data:image/png;base64,' + b64;
      await probe.decode();
      if (probe.naturalWidth === mt.w && probe.naturalHeight === mt.h) { await setMask(b64); maskInfo(`started from ${prior.name}`); }
    } catch (e) { /* not a usable mask: start empty */ }
  }
  status(`mask tool: ${name}; B box, A/R brushes, Enter refine, Ctrl+S save, G grow (H for all keys)`);
}

// One server request at a time; the answer replaces the mask (the previous one goes to undo).
let maskQueue = Promise.resolve();
function maskEnqueue(f) {
  maskQueue = maskQueue.then(f).catch((e) => status(e.message, true));
  return maskQueue;
}
function maskRequest(label, path, body, { keepStrokes = true } = {}) {
  if (!mt.photo) { status('mask tool: open a photo first', true); return Promise.resolve(); }
  return maskEnqueue(async () => {
    mt.busy = { text: `${label}...` };
    drawMask();
    const t0 = performance.now();
    try {
      const r = await postJSON(path, { photo: mt.photo, ...body });
      pushUndo();
      if (!keepStrokes) mt.strokes = [];
      await setMask(r.mask);
      const msg = `${label}: ${r.pixels} px in ${r.seconds.toFixed(2)} s (round trip ${((performance.now() - t0) / 1000).toFixed(2)} s)`;
      maskInfo(label + (r.warnings.length ? ` (${r.warnings.length} warnings)` : ''));
      status(r.warnings.length ? `${msg}; ${r.warnings.join('; ')}` : msg, r.warnings.length > 0);
    } catch (e) {
      status(`${label}: ${e.message}`, true);
    } finally {
      mt.busy = null;
      drawMask();
    }
  });
}
const maskAuto = () => maskRequest('auto mask', '/api/mask/auto', {}, { keepStrokes: false });
const workSize = () => +$('mask-work').value;
const maskBox = (b) => maskRequest('GrabCut in the box', '/api/mask/box', { box: b, work_size: workSize() }, { keepStrokes: false });
const maskRefine = () => maskRequest('refine (GrabCut)', '/api/mask/refine',
  { mask: mt.mask, strokes: mt.strokes, method: 'grabcut', work_size: workSize() });
const maskPaint = () => maskRequest('strokes applied', '/api/mask/refine', { mask: mt.mask, strokes: mt.strokes, method: 'paint' });
function maskClear() {
  if (!mt.photo) return;
  pushUndo();
  mt.strokes = [];
  setMask(null);
}
async function maskSave() {
  await maskQueue;
  if (!mt.photo) throw new Error('mask tool: open a photo first');
  if (!mt.mask) throw new Error('mask tool: no mask to save yet (auto, box or brushes first)');
  const r = await postJSON('/api/mask/save', { photo: mt.photo, mask: mt.mask, output: $('mask-name').value });
  mt.saved = r.name;
  status(`saved ${r.name} (${r.pixels} px) in ${state.outputDir || '--out'}`);
  await refreshFiles();
  return r.name;
}
async function maskGrow() {
  const input = await maskSave();
  const species = $('species').value, season = $('season').value, seed = +$('seed').value;
  for (const n of state.grown) { const m = state.meshes[n]; if (m) { scene.remove(m.group); delete state.meshes[n]; } }
  state.grown.clear();
  showMaskView(false);
  const j = await runTask({ task: 'grow', input, mask: true, species, season, seed, height: +$('height').value,
    output: uniqueName(`${input.replace(/_mask\.png$/, '').replace(/\.[^.]+$/, '')}_${species}_${season}_${seed}`, '.glb') });
  if (j.state === 'done') { placeSideBySide(); frameAll(); }
  return j;
}
const reportErrors = (p) => Promise.resolve(p).catch((e) => status(e.message, true));

// Pointer input (mouse, pen and touch): left/one-finger drag draws with the tool, right or
// middle drag pans, the wheel zooms about the pointer.
maskCanvas.addEventListener('contextmenu', (ev) => ev.preventDefault());
maskCanvas.addEventListener('pointerdown', (ev) => {
  if (!mt.img || mt.drag || mt.pan) return;
  maskCanvas.setPointerCapture(ev.pointerId);
  if (ev.button === 1 || ev.button === 2) { mt.pan = { id: ev.pointerId, x: ev.offsetX, y: ev.offsetY }; return; }
  if (ev.button !== 0) return;
  const p = toPhoto(ev.offsetX, ev.offsetY);
  if (mt.tool === 'box') mt.drag = { id: ev.pointerId, box: [p, p] };
  else mt.drag = { id: ev.pointerId, stroke: { mode: mt.tool, radius: brushRadius(), points: [p.map((v) => +v.toFixed(1))] } };
  drawMask();
});
maskCanvas.addEventListener('pointermove', (ev) => {
  mt.pointer = [ev.offsetX, ev.offsetY];
  if (mt.pan && ev.pointerId === mt.pan.id) {
    mt.ox += ev.offsetX - mt.pan.x; mt.oy += ev.offsetY - mt.pan.y;
    mt.pan.x = ev.offsetX; mt.pan.y = ev.offsetY;
  } else if (mt.drag && ev.pointerId === mt.drag.id) {
    const p = toPhoto(ev.offsetX, ev.offsetY);
    if (mt.drag.box) mt.drag.box[1] = p;
    else {
      const pts = mt.drag.stroke.points, last = pts[pts.length - 1];
      // Points a third of the brush apart: smooth strokes, small requests.
      if (Math.hypot(p[0] - last[0], p[1] - last[1]) >= Math.max(0.5, mt.drag.stroke.radius / 3)) pts.push(p.map((v) => +v.toFixed(1)));
    }
  }
  drawMask();
});
function endPointer(ev) {
  if (mt.pan && ev.pointerId === mt.pan.id) { mt.pan = null; return; }
  if (!mt.drag || ev.pointerId !== mt.drag.id) return;
  const d = mt.drag;
  mt.drag = null;
  if (ev.type === 'pointercancel') return drawMask();
  if (d.box) {
    const [a, b] = d.box;
    const box = [Math.min(a[0], b[0]), Math.min(a[1], b[1]), Math.max(a[0], b[0]), Math.max(a[1], b[1])].map(Math.round);
    if (box[2] - box[0] < kMinBoxPx || box[3] - box[1] < kMinBoxPx) { status('mask tool: drag a larger box around the tree', true); return drawMask(); }
    maskBox(box);
  } else {
    pushUndo();
    mt.strokes.push(d.stroke);
    maskInfo('Enter refines with GrabCut, P applies the strokes as painted');
    if ($('mask-auto-refine').checked) maskRefine();
  }
  drawMask();
}
maskCanvas.addEventListener('pointerup', endPointer);
maskCanvas.addEventListener('pointercancel', endPointer);
maskCanvas.addEventListener('pointerleave', () => { mt.pointer = null; drawMask(); });
maskCanvas.addEventListener('wheel', (ev) => {
  if (!mt.img) return;
  ev.preventDefault();
  const k = Math.exp(-ev.deltaY * 0.0015);
  const [px, py] = toPhoto(ev.offsetX, ev.offsetY);
  mt.scale = Math.min(40, Math.max(0.02, mt.scale * k));
  mt.ox = ev.offsetX - px * mt.scale; mt.oy = ev.offsetY - py * mt.scale;
  drawMask();
}, { passive: false });

// Keys while the mask tool is shown; true when the key was the tool's (or is ignored there).
function maskKey(ev) {
  if (!maskVisible()) return false;
  const k = ev.key.toLowerCase();
  const ctrl = ev.ctrlKey || ev.metaKey;
  const take = (f) => { ev.preventDefault(); reportErrors(f()); return true; };
  if (ctrl && k === 's') return take(maskSave);
  if (ev.target.closest && ev.target.closest('input, select, textarea')) return false;
  if (ctrl && (k === 'y' || (k === 'z' && ev.shiftKey))) return take(maskRedo);
  if (ctrl && k === 'z') return take(maskUndo);
  if (ctrl || ev.altKey) return true;
  if (k === 'b') return take(() => setTool('box'));
  if (k === 'a') return take(() => setTool('add'));
  if (k === 'r') return take(() => setTool('remove'));
  if (k === 'u') return take(maskAuto);
  if (k === 'enter') return take(maskRefine);
  if (k === 'p') return take(maskPaint);
  if (k === 'g') return take(maskGrow);
  if (k === 'f') return take(fitPhoto);
  if (k === '[' || k === ']') return take(() => setBrush(brushRadius() * (k === ']' ? 1.25 : 0.8) + (k === ']' ? 1 : -1)));
  if (k === 'escape') return take(() => { mt.drag = null; drawMask(); });
  // The skeleton editor's keys do nothing while the photo is shown; help and M still work.
  return !(k === 'h' || k === '?' || k === 'm');
}

$('mask-toggle').onclick = (ev) => { ev.preventDefault(); showMaskView(!maskVisible()); if (maskVisible() && !mt.img && $('mask-photo').value) reportErrors(openMaskTool($('mask-photo').value)); };
$('mask-open').onclick = () => reportErrors(openMaskTool($('mask-photo').value));
$('mask-upload').onchange = async (ev) => {
  const file = ev.target.files[0];
  if (!file) return;
  try {
    const r = await api('/api/upload?name=' + enc(file.name), { method: 'POST', body: file });
    const { name } = await r.json();
    await refreshFiles();
    await openMaskTool(name);
  } catch (e) { status(`${file.name}: ${e.message}`, true); }
  ev.target.value = '';
};
for (const b of document.querySelectorAll('#mask-panel .tools button[data-tool]')) b.onclick = () => setTool(b.dataset.tool);
$('mask-auto').onclick = () => reportErrors(maskAuto());
$('mask-refine').onclick = () => reportErrors(maskRefine());
$('mask-paint').onclick = () => reportErrors(maskPaint());
$('mask-undo').onclick = () => reportErrors(maskUndo());
$('mask-redo').onclick = () => reportErrors(maskRedo());
$('mask-clear').onclick = () => maskClear();
$('mask-save').onclick = () => reportErrors(maskSave());
$('mask-grow').onclick = () => reportErrors(maskGrow());
$('mask-brush').oninput = () => setBrush(brushRadius());
setTool('box');

// ---------------------------------------------------------------- render loop
function renderNow() {
  dirty = false;
  renderer.render(scene, camera);
}
function loop(t) {
  requestAnimationFrame(loop);
  if (!dirty) return;
  dirty = false;
  renderer.render(scene, camera);
  if (state.interacting) state.frames.push(t);
  adaptBudget(t);
}

// Hooks for the end-to-end tests and the load/orbit measurements (docs/view.md).
window.tv = {
  ready: false, loadMs: null, error: null, state,
  nodeScreen: (id) => { syncMatrices(); const s = screenOf(state.edit, id); return { x: s.x, y: s.y }; },
  draft: () => state.edit && state.edit.draft,
  edits: () => state.edit && state.edit.edits,
  idle: () => queue,
  frame: () => { frameAll(); renderNow(); },
  setView: (az, el) => {  // camera around the target: azimuth from -Y, elevation (degrees)
    const d = camera.position.distanceTo(controls.target);
    const a = THREE.MathUtils.degToRad(az), e = THREE.MathUtils.degToRad(el);
    camera.position.copy(controls.target).add(new THREE.Vector3(Math.sin(a) * Math.cos(e), -Math.cos(a) * Math.cos(e), Math.sin(e)).multiplyScalar(d));
    controls.update();
    renderNow();
  },
  // Orbits for `frames` animation frames with the level of detail of a user's drag; returns
  // the frame intervals in ms.
  orbit: (frames) => new Promise((resolve) => {
    state.interacting = true;
    applyBudget();
    const times = [];
    let i = 0;
    const step = (t) => {
      times.push(t);
      if (i++ >= frames) {
        state.interacting = false;
        applyBudget();
        resolve(times.slice(1).map((v, k) => v - times[k]));
        return;
      }
      const off = camera.position.clone().sub(controls.target);
      off.applyAxisAngle(new THREE.Vector3(0, 0, 1), 0.02);
      camera.position.copy(controls.target).add(off);
      controls.update();
      renderer.render(scene, camera);
      renderer.getContext().finish();
      dirty = false;
      adaptBudget(performance.now());
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }),
  mask: {
    info: () => ({ photo: mt.photo, width: mt.w, height: mt.h, visible: maskVisible(), busy: !!mt.busy,
      pixels: mt.bits ? mt.bits.reduce((s, v) => s + v, 0) : 0, strokes: mt.strokes.length, undo: mt.undo.length, redo: mt.redo.length, saved: mt.saved }),
    bits: () => (mt.bits ? Array.from(mt.bits) : null),
    strokes: () => mt.strokes.map((x) => ({ ...x, points: x.points.map((q) => [...q]) })),
    toScreen: (x, y) => { const r = maskCanvas.getBoundingClientRect(); const [cx, cy] = toCanvas(x, y); return { x: r.left + cx, y: r.top + cy }; },
    idle: () => maskQueue,
  },
  budget: () => currentBudget(),
  drawnPoints: () => Object.values(state.clouds).reduce((s, c) => s + c.points.geometry.drawRange.count, 0),
};

resize();
requestAnimationFrame(loop);
refreshFiles()
  .then(() => {
    frameAll();
    renderer.render(scene, camera);
    window.tv.loadMs = performance.now();
    window.tv.ready = true;
    status(`${state.files.length} files; H for keys and mouse`);
    // `treerecon view PHOTO.jpg` (or #mask=NAME in the URL) opens the mask tool with the photo.
    const hash = decodeURIComponent((location.hash.match(/^#mask=(.+)$/) || [])[1] || '');
    const start = hash || state.maskPhoto;
    if (!start && !state.files.some((f) => f.kind === 'image')) $('mask-panel').open = false;  // scans: out of the way
    if (start) return openMaskTool(start);
  })
  .catch((e) => { window.tv.error = e.message; status(e.message, true); });
