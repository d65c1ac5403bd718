// End-to-end tests of Eclat's glTF export and browser viewer, in headless
// Chromium (Debian's /usr/bin/chromium driven by playwright-core):
//   node run.mjs [path/to/eclat]      (default: ../../target/debug/eclat)
// Checks: the GLB passes the Khronos validator; `eclat render x.glb` gives the
// radiosity image back; the static viewer (opened from disk) loads without
// console errors and is not blank; W moves the camera; flat and wireframe
// toggles work; the live viewer's iteration / unshot / elapsed advance while
// a solve runs; the server only serves its own files and binds loopback.
// Ends with a "N passed, M failed" line; exit code 1 on any failure.
import { spawn, execFileSync } from 'node:child_process';
import { mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import validator from 'gltf-validator';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const eclatBin = path.resolve(process.argv[2] || path.join(here, '../../target/debug/eclat'));
const out = path.join(here, 'out');
rmSync(out, { recursive: true, force: true });
mkdirSync(out, { recursive: true });

let passed = 0, failed = 0;
const figures = {};
function check(name, ok, detail = '') {
  if (ok) passed++; else failed++;
  console.log(`${ok ? 'ok    ' : 'FAILED'} ${name}${detail ? ' — ' + detail : ''}`);
}
const eclat = (args) => execFileSync(eclatBin, args, { cwd: out, stdio: ['ignore', 'pipe', 'pipe'] }).toString();
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const t0 = Date.now();

// ---- Export, validation, reload -------------------------------------------
eclat(['radiosity', '--elements', '1000', '--glb', 'cb.glb', '--html', 'html', '-o', 'cb.exr',
  '--resolution', '128x128', '--spp', '8', '-q']);
const report = await validator.validateBytes(new Uint8Array(readFileSync(path.join(out, 'cb.glb'))));
const iss = report.issues;
figures.validator = `${iss.numErrors} errors, ${iss.numWarnings} warnings, ${iss.numInfos} infos, ${iss.numHints} hints`;
check('gltf-validator: no errors or warnings', iss.numErrors === 0 && iss.numWarnings === 0, figures.validator);
for (const m of iss.messages.filter((m) => m.severity <= 1)) console.log(`       ${m.code} ${m.pointer}: ${m.message}`);

eclat(['render', 'cb.glb', '-o', 're.exr', '--resolution', '128x128', '--spp', '8', '-q']);
const cmp = JSON.parse(eclat(['compare', 're.exr', 'cb.exr', '--json']));
const means = ['r', 'g', 'b'].map((c, k) => cmp.mean ? Math.abs(cmp.mean[k] / cmp.reference_mean[k] - 1) : NaN);
// Quads are bilinear in the radiosity image and two triangles in the glTF:
// close, not identical (tests/viewer.rs checks the vertex values exactly).
check('eclat render cb.glb reproduces the radiosity image (means within 0.5 %)', means.every((m) => m < 0.005),
  JSON.stringify(cmp));

// ---- Browser ------------------------------------------------------------
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});

async function openPage(url) {
  const page = await browser.newPage({ viewport: { width: 640, height: 480 } });
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => (window.eclat && (window.eclat.frames > 10 || window.eclat.error)), null, { timeout: 60000 });
  return { page, errors };
}

// Pixel statistics of a PNG screenshot, decoded by the browser itself.
async function stats(page, png) {
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = 'data:image/png;base64,' + b64;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width; c.height = img.height;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    let sum = 0, sum2 = 0, lit = 0;
    const n = d.length / 4;
    for (let i = 0; i < d.length; i += 4) {
      const y = (d[i] + d[i + 1] + d[i + 2]) / 3;
      sum += y; sum2 += y * y;
      if (Math.abs(d[i] - 32) + Math.abs(d[i + 1] - 32) + Math.abs(d[i + 2] - 32) > 12) lit++;
    }
    const mean = sum / n;
    return { mean, std: Math.sqrt(sum2 / n - mean * mean), litFraction: lit / n, pixels: Array.from(d.filter((_, i) => i % 16 === 0)) };
  }, png.toString('base64'));
}
function meanAbsDiff(a, b) {
  let s = 0;
  for (let i = 0; i < a.pixels.length; i++) s += Math.abs(a.pixels[i] - b.pixels[i]);
  return s / a.pixels.length;
}
function frameTime(samples) {
  const s = samples.slice(5).sort((x, y) => x - y);
  return s.length ? s[Math.floor(s.length / 2)] : NaN;
}

{
  const url = pathToFileURL(path.join(out, 'html', 'index.html')).href;
  const { page, errors } = await openPage(url);
  const shot = await page.screenshot();
  writeFileSync(path.join(out, 'static.png'), shot);
  const s = await stats(page, shot);
  check('static viewer (file://) loads without console errors', errors.length === 0 && !(await page.evaluate(() => window.eclat.error)),
    errors.join(' | '));
  check('canvas is not blank', s.std > 15 && s.litFraction > 0.3, `mean ${s.mean.toFixed(1)}, std ${s.std.toFixed(1)}, lit ${(100 * s.litFraction).toFixed(0)} %`);
  await sleep(1500);
  const ft = frameTime(await page.evaluate(() => window.eclat.frameTimes));
  figures.frameTimeSmall = `${ft.toFixed(1)} ms median frame interval, ${await page.evaluate(() => window.eclat.triangles)} triangles`;
  const before = await page.evaluate(() => window.eclat.cameraPosition());
  await page.keyboard.down('w');
  await sleep(700);
  await page.keyboard.up('w');
  await sleep(300);
  const after = await page.evaluate(() => window.eclat.cameraPosition());
  const shotW = await page.screenshot();
  writeFileSync(path.join(out, 'static-w.png'), shotW);
  const sw = await stats(page, shotW);
  const moved = Math.hypot(after[0] - before[0], after[1] - before[1], after[2] - before[2]);
  check('pressing W moves the camera and changes the view', moved > 0 && meanAbsDiff(s, sw) > 1,
    `moved ${moved.toFixed(3)}, mean pixel change ${meanAbsDiff(s, sw).toFixed(2)}`);
  await page.click('#scene-camera');
  await page.check('#wireframe');
  await sleep(300);
  const shotWire = await page.screenshot();
  writeFileSync(path.join(out, 'wireframe.png'), shotWire);
  const swire = await stats(page, shotWire);
  await page.uncheck('#wireframe');
  await page.check('#flat');
  await sleep(300);
  const shotFlat = await page.screenshot();
  writeFileSync(path.join(out, 'flat.png'), shotFlat);
  const sflat = await stats(page, shotFlat);
  check('wireframe and flat toggles change the image without errors',
    meanAbsDiff(s, swire) > 1 && meanAbsDiff(s, sflat) > 0.05 && errors.length === 0,
    `wireframe ${meanAbsDiff(s, swire).toFixed(2)}, flat ${meanAbsDiff(s, sflat).toFixed(3)}`);
  await page.close();
}

// ---- Live mode and the server's safety ------------------------------------
function startServer(args) {
  return new Promise((resolve, reject) => {
    const p = spawn(eclatBin, args, { cwd: out, stdio: ['ignore', 'ignore', 'pipe'] });
    let err = '';
    p.stderr.on('data', (d) => {
      err += d;
      const m = /serving (http:\/\/[^ ]+\/)/.exec(err);
      if (m) resolve({ proc: p, url: m[1] });
    });
    p.on('exit', (code) => reject(new Error(`eclat exited (${code}) before serving:\n${err}`)));
  });
}
function rawGet(url, requestLine) {
  const u = new URL(url);
  return new Promise((resolve) => {
    const s = net.connect(+u.port, u.hostname, () => s.write(`${requestLine}\r\nHost: ${u.host}\r\nConnection: close\r\n\r\n`));
    let data = '';
    s.on('data', (d) => { data += d; });
    s.on('end', () => resolve(+(/^HTTP\/1\.[01] (\d+)/.exec(data) || [0, 0])[1]));
    s.on('error', () => resolve(-1));
  });
}
function canConnect(host, port) {
  return new Promise((resolve) => {
    const s = net.connect(port, host, () => { s.destroy(); resolve(true); });
    s.on('error', () => resolve(false));
    s.setTimeout(2000, () => { s.destroy(); resolve(false); });
  });
}

{
  const { proc, url } = await startServer(['radiosity', '--serve', '--port', '0', '--elements', '1500', '--matrix-memory', '0',
    '--tolerance', '1e-6', '--no-image', '-q']);
  try {
    check('server binds loopback by default', new URL(url).hostname === '127.0.0.1', url);
    const external = Object.values(os.networkInterfaces()).flat().find((i) => i && i.family === 'IPv4' && !i.internal);
    if (external) {
      check('server is not reachable on a non-loopback address', !(await canConnect(external.address, +new URL(url).port)), external.address);
    }
    const traversal = ['GET /../Cargo.toml HTTP/1.1', 'GET /%2e%2e/%2e%2e/etc/passwd HTTP/1.1', 'GET /..%2f..%2fetc%2fpasswd HTTP/1.1',
      'GET /solution.glb/../../Cargo.toml HTTP/1.1', 'GET //etc/passwd HTTP/1.1', 'GET /web/viewer.js HTTP/1.1'];
    const codes = [];
    for (const r of traversal) codes.push(await rawGet(url, r));
    check('requests outside the served files get 404', codes.every((c) => c === 404), codes.join(' '));
    const ok = await rawGet(url, 'GET /solution.glb HTTP/1.1');
    const post = await rawGet(url, 'POST / HTTP/1.1');
    check('own files are served, other methods refused', ok === 200 && post === 405, `GET ${ok}, POST ${post}`);

    const { page, errors } = await openPage(url);
    await page.waitForFunction(() => window.eclat.live && window.eclat.live.iteration > 0, null, { timeout: 60000 });
    const a = await page.evaluate(() => ({ ...window.eclat.live, shown: window.eclat.shownGeneration }));
    const shot1 = await page.screenshot();
    writeFileSync(path.join(out, 'live-1.png'), shot1);
    await sleep(3000);
    const b = await page.evaluate(() => ({ ...window.eclat.live, shown: window.eclat.shownGeneration }));
    const shot2 = await page.screenshot();
    writeFileSync(path.join(out, 'live-2.png'), shot2);
    const text = await page.textContent('#live');
    check('live numbers advance while the solve runs',
      b.iteration > a.iteration && b.elapsed > a.elapsed && b.unshot < a.unshot && b.shown > a.shown,
      `iteration ${a.iteration} -> ${b.iteration}, unshot ${a.unshot.toExponential(2)} -> ${b.unshot.toExponential(2)}, ` +
      `elapsed ${a.elapsed.toFixed(2)} -> ${b.elapsed.toFixed(2)} s, colour updates ${a.shown} -> ${b.shown}`);
    check('live page shows iteration, unshot energy and elapsed time', /iteration\s+\d+/.test(text) && /unshot/.test(text) && /elapsed/.test(text), text.replace(/\n/g, '; '));
    check('live page has no console errors', errors.length === 0, errors.join(' | '));
    await page.close();
  } finally {
    proc.kill('SIGTERM');
  }
}

// Hierarchical radiosity: the page follows the refinement passes (new meshes).
{
  const { proc, url } = await startServer(['radiosity', '--method', 'hierarchical', '--bf-epsilon', '0.1', '--serve',
    '--port', '0', '--no-image', '-q']);
  try {
    const { page, errors } = await openPage(url);
    await page.waitForFunction(() => window.eclat.live && window.eclat.live.done && window.eclat.mesh === window.eclat.live.mesh,
      null, { timeout: 120000 });
    await sleep(500);
    const r = await page.evaluate(() => ({ mesh: window.eclat.mesh, triangles: window.eclat.triangles, live: window.eclat.live }));
    const shot = await page.screenshot();
    writeFileSync(path.join(out, 'hierarchical.png'), shot);
    const s = await stats(page, shot);
    check('hierarchical live: the page shows the final refined mesh', r.mesh > 0 && r.triangles > 1000 && s.std > 15 && errors.length === 0,
      `mesh generation ${r.mesh}, ${r.triangles} triangles, ${r.live.elements} elements, ${r.live.iteration} passes ${errors.join(' | ')}`);
    await page.close();
  } finally {
    proc.kill('SIGTERM');
  }
}

await browser.close();
console.log(`figures: validator ${figures.validator}; frame ${figures.frameTimeSmall}; total ${((Date.now() - t0) / 1000).toFixed(1)} s`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
