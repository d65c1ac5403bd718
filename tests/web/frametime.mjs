// Frame time of the browser viewer on a big solution (not part of CI: the
// solve and the software WebGL of headless Chromium take minutes):
//   node frametime.mjs [path/to/eclat] [bf-epsilon]   (defaults: ../../target/debug/eclat, 0.01)
// Solves the Cornell box hierarchically (bf-epsilon 0.01, min-area 1e-7: about
// 1M leaf elements), exports GLB, serves it with `eclat view`, and reports the
// requestAnimationFrame intervals (performance.now()) of headless Chromium,
// whose WebGL is SwiftShader (CPU) on machines without a GPU.
import { execFileSync, spawn } from 'node:child_process';
import { mkdirSync, statSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const eclatBin = path.resolve(process.argv[2] || path.join(here, '../../target/debug/eclat'));
const eps = process.argv[3] || '0.01';
const out = path.join(here, 'out');
mkdirSync(out, { recursive: true });
const glb = path.join(out, `cornell-hr-${eps}.glb`);

let t = Date.now();
const log = execFileSync(eclatBin, ['radiosity', '--method', 'hierarchical', '--bf-epsilon', eps, '--min-area', '1e-7',
  '--glb', glb, '--no-image', '-q'], { stdio: ['ignore', 'pipe', 'pipe'] }).toString();
console.log(`solve + export: ${((Date.now() - t) / 1000).toFixed(1)} s, ${(statSync(glb).size / 1048576).toFixed(1)} MiB GLB`);

const server = spawn(eclatBin, ['view', glb, '--port', '0'], { stdio: ['ignore', 'ignore', 'pipe'] });
const url = await new Promise((resolve, reject) => {
  let err = '';
  server.stderr.on('data', (d) => { err += d; const m = /serving (http:\/\/[^ ]+\/)/.exec(err); if (m) resolve(m[1]); });
  server.on('exit', (c) => reject(new Error(`eclat view exited ${c}: ${err}`)));
});
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 480 } });
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  t = Date.now();
  await page.goto(url);
  await page.waitForFunction(() => window.eclat && (window.eclat.frames >= 1 || window.eclat.error), null, { timeout: 600000, polling: 1000 });
  const load = (Date.now() - t) / 1000;
  await page.waitForFunction(() => window.eclat.frames >= 12 || window.eclat.error, null, { timeout: 900000, polling: 1000 });
  const r = await page.evaluate(() => ({ times: window.eclat.frameTimes.slice(2), triangles: window.eclat.triangles,
    vertices: window.eclat.vertices, buildMs: window.eclat.buildMs, error: window.eclat.error }));
  await page.screenshot({ path: path.join(out, `frametime-${eps}.png`) });
  const s = [...r.times].sort((a, b) => a - b);
  const median = s[Math.floor(s.length / 2)];
  const mean = s.reduce((a, b) => a + b, 0) / s.length;
  console.log(`${r.triangles} triangles, ${r.vertices} vertices; page load to first frame ${load.toFixed(1)} s (mesh build ${(r.buildMs / 1000).toFixed(1)} s)`);
  console.log(`frame time over ${s.length} frames: median ${median.toFixed(0)} ms, mean ${mean.toFixed(0)} ms, min ${s[0].toFixed(0)} ms, max ${s[s.length - 1].toFixed(0)} ms`);
  console.log(errors.length || r.error ? `errors: ${errors.join(' | ')} ${r.error || ''}` : 'no console errors');
} finally {
  await browser.close();
  server.kill('SIGTERM');
}
