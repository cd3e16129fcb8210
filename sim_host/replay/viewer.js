// lwrctl replay viewer (issue 22). Bundled with three.js by esbuild at build time
// (sim_host/replay/CMakeLists.txt) and inlined into every run's replay.html. It only
// draws what the run recorded (sim_host/src/replay.cpp): the plant's DH frames, its
// collision shapes, forces, torques, mode; no kinematics are computed here.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

const D = JSON.parse(document.getElementById('lwrctl-data').textContent);
const S = D.scene;
const N = D.t.length;
const T = D.t;

// Value i of series `name` at sample k.
const val = (name, k, i = 0) => D[name].v[k * D[name].stride + i];
const vec3 = (name, k, i = 0) =>
  new THREE.Vector3(val(name, k, 3 * i), val(name, k, 3 * i + 1), val(name, k, 3 * i + 2));

const MODE_COLORS = ['#999999', '#3a8f3a', '#d9a400', '#e07b00', '#d9a400', '#c62828', '#8e24aa',
  '#6d0000', '#1565c0'];
const TASK_COLORS = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#8c564b'];
const JOINT_COLORS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2'];
// Arrow length: 1 cm per newton up to 30 N, then logarithmic (impacts reach 100s of N).
const arrowLength = (n) => (n <= 30 ? 0.01 * n : 0.3 * (1 + Math.log(n / 30) / 2));

// ---- 3D scene -------------------------------------------------------------------------
const view = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.domElement.className = 'three';
view.prepend(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color('#eef0f3');
const camera = new THREE.PerspectiveCamera(36, 1, 0.01, 50);
camera.up.set(0, 0, 1);
camera.position.set(1.0, -1.15, 0.95);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(-0.22, 0, 0.46);
controls.update();
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(2, -3, 4);
scene.add(sun);
const grid = new THREE.GridHelper(2, 20, 0xaaaaaa, 0xd0d0d0);
grid.rotation.x = Math.PI / 2;
scene.add(grid);
const world = new THREE.AxesHelper(0.25);  // world frame: x red, y green, z blue
scene.add(world);

// Links: the plant's collision geometry (Plant::link_shape) in DH frame l, moved by the
// recorded pose of frame l.
const linkFrames = [];
const linkMaterials = [];
const baseColor = new THREE.Color('#ff8a1f');
for (let l = 1; l <= 7; ++l) {
  const sh = S.links[l - 1];
  const g = new THREE.Group();
  const mat = new THREE.MeshStandardMaterial({ color: l === 7 ? '#444444' : baseColor, roughness: 0.55 });
  let mesh;
  if (sh.half_length > 0) {
    mesh = new THREE.Mesh(new THREE.CylinderGeometry(sh.radius, sh.radius, 2 * sh.half_length, 32), mat);
    mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), new THREE.Vector3(...sh.axis).normalize());
  } else {
    mesh = new THREE.Mesh(new THREE.SphereGeometry(Math.max(sh.radius, 1e-3), 24, 16), mat);
  }
  mesh.position.set(...sh.center);
  g.add(mesh);
  if (l === 7) g.add(new THREE.AxesHelper(0.08));  // the flange frame
  scene.add(g);
  linkFrames.push(g);
  linkMaterials.push(mat);
}
// Base pedestal at DH frame 0 (drawn for orientation; not part of the plant's contacts).
const base = new THREE.Mesh(new THREE.CylinderGeometry(0.09, 0.11, 0.08, 32),
  new THREE.MeshStandardMaterial({ color: '#555b66' }));
base.rotation.x = Math.PI / 2;
base.position.set(0, 0, -0.04);
scene.add(base);

if (S.platform.enabled) {
  const h = S.platform.half_extents;
  const box = new THREE.Mesh(new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]),
    new THREE.MeshStandardMaterial({ color: '#8fa3b8', transparent: true, opacity: 0.85 }));
  box.position.set(S.platform.top_center[0], S.platform.top_center[1], S.platform.top_center[2] - h[2]);
  scene.add(box);
}

// Task targets: a sphere at x_d for xyz tasks, a vertical line through (x, y) for xy tasks.
S.tasks.forEach((tk, i) => {
  if (tk.kind !== 'position') return;
  const color = TASK_COLORS[i % TASK_COLORS.length];
  if ((tk.axes & 4) === 0) {
    const geo = new THREE.BufferGeometry().setFromPoints([
      new THREE.Vector3(tk.x_d[0], tk.x_d[1], 0), new THREE.Vector3(tk.x_d[0], tk.x_d[1], 1.3)]);
    scene.add(new THREE.Line(geo, new THREE.LineDashedMaterial({ color, dashSize: 0.03, gapSize: 0.02 }))
      .computeLineDistances());
  } else {
    const s = new THREE.Mesh(new THREE.SphereGeometry(0.012, 16, 12), new THREE.MeshBasicMaterial({ color }));
    s.position.set(...tk.x_d);
    scene.add(s);
  }
});

function makeLabel(color) {
  const c = document.createElement('canvas');
  c.width = 256; c.height = 64;
  const tex = new THREE.CanvasTexture(c);
  const sp = new THREE.Sprite(new THREE.SpriteMaterial({ map: tex, depthTest: false }));
  sp.scale.set(0.2, 0.05, 1);
  sp.userData = { c, tex, color, text: '' };
  scene.add(sp);
  return sp;
}
function setLabel(sp, text) {
  if (sp.userData.text === text) return;
  const { c, tex, color } = sp.userData;
  const g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  g.font = 'bold 34px sans-serif';
  g.fillStyle = 'rgba(255,255,255,0.8)';
  g.fillRect(0, 8, Math.min(c.width, g.measureText(text).width + 16), 46);
  g.fillStyle = color;
  g.fillText(text, 8, 43);
  tex.needsUpdate = true;
  sp.userData.text = text;
}
// An arrow along +y of its group: a shaft (scaled to the length) and a cone head.
const shaftGeo = new THREE.CylinderGeometry(1, 1, 1, 12).translate(0, 0.5, 0);
const headGeo = new THREE.ConeGeometry(1, 1, 16).translate(0, -0.5, 0);
function makeArrow(color) {
  const a = new THREE.Group();
  const mat = new THREE.MeshStandardMaterial({ color, roughness: 0.4 });
  a.userData.shaft = new THREE.Mesh(shaftGeo, mat);
  a.userData.head = new THREE.Mesh(headGeo, mat);
  a.add(a.userData.shaft, a.userData.head);
  a.visible = false;
  scene.add(a);
  return a;
}
const Y = new THREE.Vector3(0, 1, 0);
// An arrow for force f [N] that ends at (tip = true) or starts at point p.
function showArrow(a, p, f, tip) {
  const n = f.length();
  a.visible = n > 0.05;
  if (!a.visible) return;
  const len = Math.max(arrowLength(n), 0.05);
  const dir = f.clone().divideScalar(n);
  a.position.copy(tip ? p.clone().addScaledVector(dir, -len) : p);
  a.quaternion.setFromUnitVectors(Y, dir);
  const head = Math.min(0.045, 0.4 * len);
  a.userData.shaft.scale.set(0.006, len - head, 0.006);
  a.userData.head.scale.set(0.018, head, 0.018);
  a.userData.head.position.set(0, len, 0);
}

const pushArrows = S.pushes.map(() => makeArrow('#ff5a00'));
const pushLabels = S.pushes.map(() => makeLabel('#c43c00'));
const contactArrow = makeArrow('#00a040');
const contactLabel = makeLabel('#007a30');
const impactors = S.impactors.map((im) => {
  const m = new THREE.Mesh(new THREE.SphereGeometry(im.radius, 24, 16),
    new THREE.MeshStandardMaterial({ color: '#b0b0b0', transparent: true, opacity: 0.75 }));
  scene.add(m);
  return m;
});
const trueImpactArrows = S.impactors.map(() => makeArrow('#1565c0'));
const identifiedArrow = makeArrow('#d500f9');
const identifiedPoint = new THREE.Mesh(new THREE.SphereGeometry(0.012, 16, 12),
  new THREE.MeshBasicMaterial({ color: '#d500f9' }));
identifiedPoint.visible = false;
scene.add(identifiedPoint);

document.getElementById('legend').innerHTML =
  '<i style="background:#ff5a00"></i>push' +
  '<i style="background:#00a040"></i>force on the tool (F/T sensor)' +
  (S.impactors.length ? '<i style="background:#1565c0"></i>true impact force' : '') +
  '<i style="background:#d500f9"></i>identified force / point' +
  '<i style="background:#e53935"></i>named link' +
  '<span style="margin-left:10px">arrows: 1 cm per N up to 30 N, then log</span>';

// ---- 2D strips: mode band, plots, torque bars -----------------------------------------
const band = document.getElementById('modeband');
const plotTasks = document.getElementById('plot-tasks');
const plotRes = document.getElementById('plot-residual');
const bars = document.getElementById('bars');
const t0 = N ? T[0] : 0;
const t1 = N ? T[N - 1] : 1;
const xOf = (t, w) => 40 + (w - 50) * (t - t0) / Math.max(t1 - t0, 1e-9);

function sizeCanvas(c) {
  const w = Math.max(100, Math.floor(c.clientWidth));
  if (c.width !== w) c.width = w;
  return w;
}
function drawBand() {
  const w = sizeCanvas(band);
  const g = band.getContext('2d');
  g.clearRect(0, 0, w, band.height);
  for (let k = 0; k < N; ++k) {
    const xa = xOf(T[k], w);
    const xb = k + 1 < N ? xOf(T[k + 1], w) : xa + 1;
    g.fillStyle = MODE_COLORS[D.mode[k]] || '#000';
    g.fillRect(xa, 3, Math.max(1, xb - xa + 0.5), 12);
  }
  g.fillStyle = '#333';
  g.font = '10px sans-serif';
  g.fillText('mode', 2, 13);
}
function drawPlot(c, title, lines, unitNote) {
  const w = sizeCanvas(c);
  const h = c.height;
  const g = c.getContext('2d');
  g.clearRect(0, 0, w, h);
  let lo = 0, hi = 0;
  for (const ln of lines) for (let k = 0; k < N; ++k) { const v = ln.get(k); if (v < lo) lo = v; if (v > hi) hi = v; }
  if (hi - lo < 1e-12) { hi = lo + 1; }
  const yOf = (v) => h - 14 - (h - 26) * (v - lo) / (hi - lo);
  g.strokeStyle = '#ddd';
  g.beginPath(); g.moveTo(40, yOf(0)); g.lineTo(w - 10, yOf(0)); g.stroke();
  for (const ln of lines) {
    g.strokeStyle = ln.color; g.lineWidth = 1.2; g.beginPath();
    for (let k = 0; k < N; ++k) { const x = xOf(T[k], w), y = yOf(ln.get(k)); k ? g.lineTo(x, y) : g.moveTo(x, y); }
    g.stroke();
  }
  g.fillStyle = '#333'; g.font = '10px sans-serif';
  g.fillText(hi.toPrecision(3), 2, 12);
  g.fillText(lo.toPrecision(3), 2, h - 14);
  g.font = '11px sans-serif';
  let x = 46;
  g.fillText(title, x, 11); x += g.measureText(title).width + 10;
  for (const ln of lines) { g.fillStyle = ln.color; g.fillText(ln.label, x, 11); x += g.measureText(ln.label).width + 8; }
  g.fillStyle = '#666';
  g.fillText(unitNote, w - 10 - g.measureText(unitNote).width, h - 2);
}
const plotCache = new Map();
function drawPlots() {
  const taskLines = S.tasks.map((tk, i) => ({
    label: tk.label + (tk.unit === 'm' ? ' [mm]' : tk.unit === 'N' ? ' [N]' : ''),
    color: TASK_COLORS[i % TASK_COLORS.length],
    get: (k) => val('task_error', k, i) * (tk.unit === 'm' ? 1e3 : 1),
  }));
  drawPlot(plotTasks, 'task error |e|', taskLines, 'time ' + t0.toFixed(1) + ' - ' + t1.toFixed(1) + ' s');
  const resLines = [0, 1, 2, 3, 4, 5, 6].map((j) => ({
    label: 'r' + (j + 1), color: JOINT_COLORS[j], get: (k) => val('residual', k, j) }));
  drawPlot(plotRes, 'residual r [N m]', resLines, '');
  for (const c of [band, plotTasks, plotRes]) {
    const g = c.getContext('2d');
    plotCache.set(c, g.getImageData(0, 0, c.width, c.height));
  }
}
function drawCursors(k) {
  for (const c of [band, plotTasks, plotRes]) {
    const img = plotCache.get(c);
    if (!img || img.width !== c.width) continue;
    const g = c.getContext('2d');
    g.putImageData(img, 0, 0);
    const x = xOf(T[k], c.width);
    g.strokeStyle = '#000'; g.lineWidth = 1.5;
    g.beginPath(); g.moveTo(x, 0); g.lineTo(x, c.height); g.stroke();
  }
}
let barScale = 1;
for (let k = 0; k < N; ++k) for (let j = 0; j < 7; ++j)
  barScale = Math.max(barScale, Math.abs(val('tau_ext_est', k, j)), Math.abs(val('tau_ext_true', k, j)));
function drawBars(k) {
  const g = bars.getContext('2d');
  const w = bars.width, h = bars.height, mid = (bars.width + 70) / 2 - 20;
  g.clearRect(0, 0, w, h);
  g.fillStyle = '#333'; g.font = '11px sans-serif';
  g.fillText('tau_ext per joint [N m]: estimate (bar), true (line)', 6, 13);
  g.strokeStyle = '#999';
  g.beginPath(); g.moveTo(mid + 20, 20); g.lineTo(mid + 20, h - 6); g.stroke();
  const sc = (w - 90) / 2 / barScale;
  for (let j = 0; j < 7; ++j) {
    const y = 22 + j * 20;
    const e = val('tau_ext_est', k, j), tr = val('tau_ext_true', k, j);
    g.fillStyle = '#333'; g.fillText('j' + (j + 1) + ' ' + e.toFixed(2).padStart(6), 6, y + 12);
    g.fillStyle = JOINT_COLORS[j];
    const x0 = mid + 20 + Math.min(0, e) * sc;
    g.fillRect(x0, y + 3, Math.abs(e) * sc, 12);
    g.strokeStyle = '#000'; g.lineWidth = 2;
    const xt = mid + 20 + tr * sc;
    g.beginPath(); g.moveTo(xt, y + 1); g.lineTo(xt, y + 17); g.stroke();
  }
  g.fillStyle = '#666';
  g.fillText('+-' + barScale.toPrecision(3), w - 50, h - 4);
}

// ---- state at sample k ----------------------------------------------------------------
const hud = document.getElementById('hud');
const slider = document.getElementById('time');
const tlabel = document.getElementById('tlabel');
slider.max = String(Math.max(0, N - 1));
let current = 0;
const CLASS = ['none', 'contact', 'collision'];
function setIndex(k) {
  if (!N) return;
  k = Math.max(0, Math.min(N - 1, Math.round(k)));
  current = k;
  for (let l = 1; l <= 7; ++l) {
    const b = l * 7;
    const g = linkFrames[l - 1];
    g.position.set(val('frames', k, b), val('frames', k, b + 1), val('frames', k, b + 2));
    g.quaternion.set(val('frames', k, b + 3), val('frames', k, b + 4), val('frames', k, b + 5), val('frames', k, b + 6));
  }
  const lines = [];
  S.pushes.forEach((p, i) => {
    const f = vec3('push_force', k, i);
    const pt = vec3('push_point', k, i);
    showArrow(pushArrows[i], pt, f, true);
    pushLabels[i].visible = pushArrows[i].visible;
    if (pushArrows[i].visible) {
      setLabel(pushLabels[i], p.interval + ': ' + f.length().toFixed(1) + ' N');
      pushLabels[i].position.copy(pt).add(new THREE.Vector3(0, 0, 0.06));
      lines.push('push ' + p.interval + ' at link ' + p.link + ': ' + f.length().toFixed(1) + ' N');
    }
  });
  const tip = vec3('tool_tip', k);
  // The sensor reads the robot's force on the environment (eq. 40 sign); drawn is the
  // force on the tool (its negative), from the tip like the other forces on the robot.
  const fm = vec3('f_tip', k);
  showArrow(contactArrow, tip, fm.clone().negate(), false);
  contactLabel.visible = contactArrow.visible;
  if (contactArrow.visible) {
    setLabel(contactLabel, fm.length().toFixed(1) + ' N');
    contactLabel.position.copy(tip).add(new THREE.Vector3(0.09, 0, -0.03));
  }
  S.impactors.forEach((im, i) => {
    impactors[i].position.copy(vec3('impactor_position', k, i));
    const inContact = val('impactor_contact', k, i) > 0;
    impactors[i].material.color.set(inContact ? '#1565c0' : '#b0b0b0');
    if (inContact) showArrow(trueImpactArrows[i], vec3('impactor_point', k, i), vec3('impactor_force', k, i), true);
    else trueImpactArrows[i].visible = false;
    if (inContact) lines.push('impactor ' + (i + 1) + ': true link ' + val('impactor_contact', k, i) +
      ', ' + vec3('impactor_force', k, i).length().toFixed(1) + ' N');
  });
  const named = D.collision_link[k];
  linkMaterials.forEach((m, i) => m.color.set(i + 1 === named ? '#e53935' : i === 6 ? '#444444' : baseColor));
  const fitted = D.collision_fitted[k] > 0;
  identifiedPoint.visible = fitted;
  if (fitted) {
    const p = vec3('collision_point', k);
    identifiedPoint.position.copy(p);
    showArrow(identifiedArrow, p, vec3('collision_force', k), true);
  } else identifiedArrow.visible = false;
  const mode = S.modes[D.mode[k]] || String(D.mode[k]);
  hud.textContent = 't = ' + T[k].toFixed(3) + ' s   mode: ' + mode +
    (val('fallback_blend', k) > 0 ? ' (blend ' + val('fallback_blend', k).toFixed(2) + ')' : '') +
    '\ntool force (measured): ' + fm.length().toFixed(2) + ' N' +
    '\ncollision: ' + CLASS[D.contact_class[k]] + (named ? ', link ' + named + ' named' : '') +
    (fitted ? ', identified ' + vec3('collision_force', k).length().toFixed(1) + ' N' : '') +
    (lines.length ? '\n' + lines.join('\n') : '');
  hud.style.borderLeft = '6px solid ' + (MODE_COLORS[D.mode[k]] || '#000');
  slider.value = String(k);
  tlabel.textContent = T[k].toFixed(3) + ' / ' + t1.toFixed(2) + ' s';
  drawBars(k);
  drawCursors(k);
  dirty = true;
}
function indexOfTime(t) {
  let lo = 0, hi = N - 1;
  while (lo < hi) { const m = (lo + hi + 1) >> 1; if (T[m] <= t) lo = m; else hi = m - 1; }
  return lo;
}

// ---- timeline -------------------------------------------------------------------------
let playing = false, playTime = t0, lastWall = 0, dirty = true;
const playBtn = document.getElementById('play');
const speedSel = document.getElementById('speed');
playBtn.onclick = () => {
  playing = !playing;
  playBtn.textContent = playing ? 'pause' : 'play';
  if (playing && current >= N - 1) playTime = t0; else playTime = T[current];
  lastWall = performance.now();
};
slider.oninput = () => { playTime = T[+slider.value]; setIndex(+slider.value); };
for (const c of [band, plotTasks, plotRes]) {
  const scrub = (ev) => {
    const r = c.getBoundingClientRect();
    const x = (ev.clientX - r.left) * c.width / r.width;
    const t = t0 + (x - 40) / (c.width - 50) * (t1 - t0);
    playTime = t;
    setIndex(indexOfTime(t));
  };
  c.addEventListener('pointerdown', (ev) => { scrub(ev); c.setPointerCapture(ev.pointerId); });
  c.addEventListener('pointermove', (ev) => { if (ev.buttons) scrub(ev); });
}
controls.addEventListener('change', () => { dirty = true; });

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  drawBand();
  drawPlots();
  setIndex(current);
}
window.addEventListener('resize', resize);

function frame(now) {
  if (playing) {
    playTime += (now - lastWall) / 1000 * parseFloat(speedSel.value);
    if (playTime >= t1) { playTime = t1; playing = false; playBtn.textContent = 'play'; }
    setIndex(indexOfTime(playTime));
  }
  lastWall = now;
  if (dirty) { renderer.render(scene, camera); dirty = false; }
  requestAnimationFrame(frame);
}
resize();
renderer.render(scene, camera);
requestAnimationFrame(frame);

// For the browser test (tests/replay) and the console: jump to a time and render now.
window.lwrctlReplay = {
  samples: N,
  times: T,
  scene: S,
  // Hides the links (the test compares the canvas with and without the arm).
  setArmVisible(v) { linkFrames.forEach((g) => { g.visible = v; }); renderer.render(scene, camera); },
  setTime(t) { playTime = t; setIndex(indexOfTime(t)); renderer.render(scene, camera); dirty = false; return T[current]; },
  state() {
    return {
      t: T[current],
      mode: D.mode[current],
      pushArrowsVisible: pushArrows.map((a) => a.visible),
      contactArrowVisible: contactArrow.visible,
      namedLink: D.collision_link[current],
    };
  },
};
