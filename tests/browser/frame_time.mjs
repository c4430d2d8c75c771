// Frame time of drawing a 100 000-point snapshot with the app's own ParticleView, in headless
// Chromium, WebGL and the 2D-canvas fallback. A measurement, not a timed test:
//
//   node frame_time.mjs [N=30]
//
// Serves web/ from disk through playwright routes (no Tait needed), builds a 100 000-point
// cavity-like frame (316 × 316 lattice, the outer rows marked as walls), and times N calls of
// view.draw() each followed by a pixel read-back (gl.finish / getImageData of one pixel), so the
// GPU/rasteriser work is inside the measured time. Prints the median and the spread.

import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const N = Number(process.argv[2] || '30');
const WEB = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../web');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

const browser = await chromium.launch({
  executablePath: CHROMIUM,
  headless: true,
  args: ['--no-sandbox', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
const results = {};
for (const renderer of ['webgl', '2d']) {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  await page.route('http://tait.test/**', (route) => {
    const name = new URL(route.request().url()).pathname.replace(/^\/app\//, '');
    if (name === '' || name === '/') {
      return route.fulfill({ contentType: 'text/html', body: '<!doctype html><canvas id="c" width="800" height="800"></canvas>' });
    }
    const file = path.join(WEB, path.basename(name));
    if (!fs.existsSync(file)) return route.fulfill({ status: 404, body: '' });
    return route.fulfill({ contentType: 'text/javascript', body: fs.readFileSync(file) });
  });
  await page.goto('http://tait.test/');
  if (renderer === '2d') await page.evaluate(() => localStorage.setItem('tait-renderer', '2d'));
  const r = await page.evaluate(async (n) => {
    const { ParticleView } = await import('/app/particles.js');
    const canvas = document.getElementById('c');
    const view = new ParticleView(canvas);
    const side = 316;
    const count = side * side; // 99 856 ≈ 100 000
    const x = new Float32Array(count), y = new Float32Array(count), v = new Float32Array(count), k = new Float32Array(count);
    for (let i = 0; i < count; i++) {
      const a = i % side, b = Math.floor(i / side);
      x[i] = (a + 0.5) / side; y[i] = (b + 0.5) / side;
      v[i] = Math.sin(3 * x[i]) * Math.cos(2 * y[i]);
      k[i] = a < 3 || b < 3 || a >= side - 3 || b >= side - 3 ? 1 : 0;
    }
    view.setData(x, y, v, k, -1, 1);
    const sync = () => {
      if (view.gl) { const px = new Uint8Array(4); view.gl.readPixels(0, 0, 1, 1, view.gl.RGBA, view.gl.UNSIGNED_BYTE, px); }
      else canvas.getContext('2d').getImageData(0, 0, 1, 1);
    };
    view.draw(); sync(); // warm-up: buffers uploaded, shaders compiled
    const times = [];
    for (let i = 0; i < n; i++) {
      view.zoomBy(i % 2 ? 1.01 : 1 / 1.01, 400, 400);
      const t0 = performance.now();
      view.draw();
      sync();
      times.push(performance.now() - t0);
    }
    times.sort((p, q) => p - q);
    return { mode: view.mode, drawn: view.drawnPoints, count, median: times[Math.floor(n / 2)], min: times[0], max: times[n - 1] };
  }, N);
  results[renderer] = r;
  console.log(`${renderer}: mode ${r.mode}, ${r.drawn} of ${r.count} points drawn; median ${r.median.toFixed(1)} ms per frame over ${N} frames (min ${r.min.toFixed(1)}, max ${r.max.toFixed(1)})`);
  await page.close();
}
await browser.close();
