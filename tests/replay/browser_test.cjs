// Browser test of replay.html (issue 22): Debian's chromium, headless, driven by
// puppeteer-core. Checks: the page loads with no console error or page error; the 3D
// canvas shows the arm (its pixels at t = 0 differ from those at a time the arm has
// moved); scrubbing to the middle of each push shows that push's arrow (and not at
// t = 0); the file is within the stated size limit. Optionally saves a screenshot.
//   node browser_test.cjs REPLAY.html [--screenshot OUT.png --at T] [--skip-if-missing WHY]
// Exit 0 pass, 1 fail, 77 skipped (no chromium, no puppeteer-core), with the reason.
'use strict';
const fs = require('fs');
const path = require('path');

const SKIP = 77;
const args = process.argv.slice(2);
const file = args[0];
const opt = (name) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : undefined; };
const shot = opt('--screenshot');
const shotAt = parseFloat(opt('--at') || '3');
const MAX_BYTES = 5 * 1024 * 1024;  // kMaxReplayBytes (sim_host/src/replay.hpp)

function fail(msg) { console.error('FAIL: ' + msg); process.exitCode = 1; }

let puppeteer;
try {
  puppeteer = require('puppeteer-core');
} catch (e) {
  console.log('SKIPPED: puppeteer-core not installed (scripts/deps test runs npm ci in sim_host/replay): ' + e.message);
  process.exit(SKIP);
}
const chromium = ['/usr/bin/chromium', '/usr/bin/chromium-browser'].find((p) => fs.existsSync(p));
if (!chromium) {
  console.log('SKIPPED: no chromium (Debian package chromium; scripts/deps test installs it)');
  process.exit(SKIP);
}

(async () => {
  if (!fs.existsSync(file)) {
    if (args.includes('--skip-if-missing')) {
      console.log(`SKIPPED: ${file} does not exist (${opt('--skip-if-missing')})`);
      process.exit(SKIP);
    }
    fail(`${file} does not exist`);
    return;
  }
  const size = fs.statSync(file).size;
  if (size > MAX_BYTES) fail(`${file} is ${size} bytes, over ${MAX_BYTES}`);
  const browser = await puppeteer.launch({
    executablePath: chromium,
    headless: true,
    // WebGL without a GPU: SwiftShader. No network: the file must need nothing.
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-gpu-sandbox', '--no-first-run', '--no-default-browser-check'],
  });
  try {
    const page = await browser.newPage();
    await page.setViewport({ width: 1200, height: 820 });
    const errors = [];
    const requests = [];
    page.on('console', (m) => { if (m.type() === 'error') errors.push('console: ' + m.text()); });
    page.on('pageerror', (e) => errors.push('page error: ' + e.message));
    await page.setRequestInterception(true);
    page.on('request', (r) => {
      if (!r.url().startsWith('file:') && !r.url().startsWith('data:')) requests.push(r.url());
      r.continue();
    });
    await page.goto('file://' + path.resolve(file), { waitUntil: 'load' });
    await page.waitForFunction(() => window.lwrctlReplay !== undefined, { timeout: 20000 });
    if (errors.length) fail('errors while loading:\n  ' + errors.join('\n  '));
    if (requests.length) fail('the page fetched: ' + requests.join(', '));

    const info = await page.evaluate(() => ({
      samples: window.lwrctlReplay.samples,
      t_end: window.lwrctlReplay.times[window.lwrctlReplay.samples - 1],
      pushes: window.lwrctlReplay.scene.pushes,
    }));
    if (info.samples < 2) fail('fewer than 2 samples');

    // Pixels of the WebGL canvas (preserveDrawingBuffer: the buffer is readable).
    const pixels = async (t, armVisible) => page.evaluate((tt, vis) => {
      window.lwrctlReplay.setArmVisible(vis);
      window.lwrctlReplay.setTime(tt);
      const c = document.querySelector('canvas.three');
      const o = document.createElement('canvas');
      o.width = c.width; o.height = c.height;
      o.getContext('2d').drawImage(c, 0, 0);
      const d = Array.from(o.getContext('2d').getImageData(0, 0, c.width, c.height).data);
      window.lwrctlReplay.setArmVisible(true);
      return d;
    }, t, armVisible);
    const differing = (a, b) => {
      let n = 0;
      for (let i = 0; i < a.length; i += 4)
        if (Math.abs(a[i] - b[i]) + Math.abs(a[i + 1] - b[i + 1]) + Math.abs(a[i + 2] - b[i + 2]) > 30) ++n;
      return n;
    };
    const p0 = await pixels(0, true);
    const total = p0.length / 4;
    // The arm is drawn: the canvas with the links differs from the one without them.
    const noArm = differing(p0, await pixels(0, false));
    console.log(`pixels of the arm at t = 0: ${noArm} of ${total}`);
    if (noArm < 0.01 * total) fail(`the arm covers only ${noArm} pixels at t = 0 (not drawn?)`);
    // The time the arm moved most (largest displacement of a DH frame from t = 0, from
    // the embedded data), and the canvas there against t = 0.
    const moved = await page.evaluate(() => {
      const D = JSON.parse(document.getElementById('lwrctl-data').textContent);
      const f = D.frames.v, st = D.frames.stride;
      let best = 0, bestK = 0;
      for (let k = 0; k < D.t.length; ++k)
        for (let l = 1; l <= 7; ++l) {
          const i = k * st + 7 * l;
          const d = Math.hypot(f[i] - f[7 * l], f[i + 1] - f[7 * l + 1], f[i + 2] - f[7 * l + 2]);
          if (d > best) { best = d; bestK = k; }
        }
      return { t: D.t[bestK], d: best };
    });
    const changed = differing(p0, await pixels(moved.t, true));
    console.log(`the arm moved most at t = ${moved.t} s (${(1e3 * moved.d).toFixed(1)} mm): ` +
      `${changed} pixels differ from t = 0`);
    if (moved.d < 0.005) fail(`the arm moved only ${moved.d} m in the run`);
    if (changed < 200) fail('the canvas did not change between t = 0 and the time the arm moved most');

    // Scrubbing: no push arrow at t = 0; at each push's middle its arrow is visible.
    const s0 = await page.evaluate(() => { window.lwrctlReplay.setTime(0); return window.lwrctlReplay.state(); });
    if (s0.pushArrowsVisible.some((v) => v)) fail('a push arrow is shown at t = 0');
    for (let i = 0; i < info.pushes.length; ++i) {
      const p = info.pushes[i];
      if (p.start >= info.t_end) continue;
      const tm = 0.5 * (p.start + Math.min(p.end, info.t_end));
      const s = await page.evaluate((tt) => { window.lwrctlReplay.setTime(tt); return window.lwrctlReplay.state(); }, tm);
      console.log(`t = ${s.t.toFixed(3)} s: push ${p.interval} arrow visible: ${s.pushArrowsVisible[i]}`);
      if (!s.pushArrowsVisible[i]) fail(`push ${p.interval}: no arrow at t = ${tm}`);
    }
    // Scrubbing with the slider (the user's way): the time label follows.
    await page.evaluate(() => {
      const s = document.getElementById('time');
      s.value = String(Math.floor(+s.max / 2));
      s.dispatchEvent(new Event('input'));
    });
    const label = await page.$eval('#tlabel', (e) => e.textContent);
    const st = await page.evaluate(() => window.lwrctlReplay.state());
    if (!label.startsWith(st.t.toFixed(3))) fail(`slider: label "${label}" does not show t = ${st.t}`);
    // Play for a moment: time advances.
    await page.click('#play');
    await new Promise((r) => setTimeout(r, 600));
    await page.click('#play');
    const st2 = await page.evaluate(() => window.lwrctlReplay.state());
    if (!(st2.t > st.t)) fail(`play: time did not advance (${st.t} -> ${st2.t})`);
    if (errors.length) fail('errors:\n  ' + errors.join('\n  '));

    if (shot) {
      await page.setViewport({ width: 900, height: 600 });
      await page.evaluate((tt) => window.lwrctlReplay.setTime(tt), shotAt);
      await new Promise((r) => setTimeout(r, 200));
      await page.evaluate((tt) => window.lwrctlReplay.setTime(tt), shotAt);
      await page.screenshot({ path: shot });
      console.log('screenshot: ' + shot);
    }
  } finally {
    await browser.close();
  }
  if (!process.exitCode) console.log('PASS: ' + file);
})().catch((e) => { console.error('FAIL: ' + (e.stack || e)); process.exit(1); });
