// Contract test of the web front end against a mocked server (no Tait needed).
//
//   node ui_contract.mjs [screenshot_dir]
//
// playwright-core serves web/ and answers the REST routes and the WebSocket
// stream itself (page.route, page.routeWebSocket), so the parts of the contract
// the server does not implement yet — `score` messages, the `kind` array, the
// snapshot replay endpoints — and the awkward paths — a 401 and the token,
// lagged/reset notices, a dropped connection and `?since=` resumption, stale
// status — are exercised exactly as specified. A 100 000-point frame checks the
// drawing speed.
//
// Exit code 0 when every check passes, 1 otherwise.

import { chromium } from 'playwright-core';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, '..', '..');
const SHOTS = path.resolve(process.argv[2] || path.join(os.tmpdir(), 'tait-ui-contract'));
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const ORIGIN = 'http://tait.test';
const TOKEN = 'secret-token';
const JOB = '11111111-2222-4333-8444-555555555555';
fs.mkdirSync(SHOTS, { recursive: true });

let failures = 0;
function ok(cond, what, detail = '') {
  console.log(`${cond ? 'PASS' : 'FAIL'}     ${what}${detail ? ` — ${detail}` : ''}`);
  if (!cond) failures++;
  return cond;
}

// ---- mocked data --------------------------------------------------------------

/** A binary snapshot frame in the layout of api/ws-protocol.md. */
function binaryFrame(seq, step, time, arrays) {
  const names = Object.keys(arrays);
  const count = arrays[names[0]].values.length;
  let header = JSON.stringify({
    type: 'snapshot', job: JOB, seq,
    data: { step, time, count, total: count, encoding: 'f32le', arrays: names.map((n) => ({ name: n, unit: arrays[n].unit })) },
  });
  while ((4 + Buffer.byteLength(header)) % 4) header += ' ';
  const h = Buffer.from(header, 'utf8');
  const out = Buffer.alloc(4 + h.length + 4 * count * names.length);
  out.writeUInt32LE(h.length, 0);
  h.copy(out, 4);
  let off = 4 + h.length;
  for (const n of names) {
    for (const v of arrays[n].values) { out.writeFloatLE(v, off); off += 4; }
  }
  return out;
}

/** N particles on a square lattice in [0,1]²; the outer ring is wall (kind 1) with extreme values. */
function cavityFrame(seq, step, side) {
  const n = side * side;
  const x = new Float32Array(n), y = new Float32Array(n), vx = new Float32Array(n), vy = new Float32Array(n);
  const p = new Float32Array(n), kind = new Float32Array(n);
  let walls = 0;
  for (let j = 0; j < side; j++) {
    for (let i = 0; i < side; i++) {
      const k = j * side + i;
      x[k] = (i + 0.5) / side;
      y[k] = (j + 0.5) / side;
      const wall = i < 3 || j < 3 || i >= side - 3 || j >= side - 3;
      kind[k] = wall ? 1 : 0;
      if (wall) walls++;
      vx[k] = wall ? 50 : Math.sin(Math.PI * x[k]) * y[k]; // fluid speeds ≤ 1, walls 50
      vy[k] = wall ? 0 : 0.1 * Math.cos(Math.PI * y[k]);
      p[k] = wall ? -1000 : y[k];
    }
  }
  return {
    walls, n,
    frame: binaryFrame(seq, step, step * 1e-3, {
      x: { unit: 'm', values: x }, y: { unit: 'm', values: y }, vx: { unit: 'm/s', values: vx },
      vy: { unit: 'm/s', values: vy }, p: { unit: 'Pa', values: p }, kind: { unit: '', values: kind },
    }),
  };
}

function statusInfo(status, extra = {}) {
  return {
    jobID: JOB, type: 'process', processID: 'tait-sph', case: 'lid_driven_cavity', status,
    message: status === 'running' ? 'running' : status, created: '2026-12-16T12:00:00.000Z',
    started: '2026-12-16T12:00:00.100Z', finished: null, updated: '2026-12-16T12:00:01.000Z', progress: 40,
    metrics: { step: 400, simulated_time: 0.4, dt: 1e-3, dt_limit: 'cfl', eta_seconds: 75, particle_steps_per_second: 2.5e5, particles: { fluid: 2500, boundary: 636 }, residuals: {} },
    links: [], ...extra,
  };
}

const SUMMARY = {
  case: 'lid_driven_cavity', status: 'completed', reason: null, steps: 1000, wall_seconds: 12.5,
  particle_steps_per_second: 250000, errors: { ghia_u_rel_l2: 0.0123456, ghia_v_rel_l2: 0.00098765 },
  provenance: { case_sha256: 'ab'.repeat(32) },
};
const GHIA = [[0, 0], [0.0547, -0.03717], [0.0625, -0.04192], [0.0703, -0.04775], [0.1016, -0.06434], [0.1719, -0.1015],
  [0.2813, -0.15662], [0.4531, -0.2109], [0.5, -0.20581], [0.6172, -0.13641], [0.7344, 0.00332], [0.8516, 0.23151],
  [0.9531, 0.68717], [0.9609, 0.73722], [0.9688, 0.78871], [0.9766, 0.84123], [1, 1]];
const SCORE = {
  type: 'score', job: JOB, seq: 0,
  data: {
    step: 1000, time: 1.0, errors: { ghia_u_rel_l2: 0.0123456, ghia_v_rel_l2: 0.00098765 },
    profiles: [{
      name: 'u along the vertical centreline x = 0.5', axis: 'y', axis_unit: 'm', quantity: 'u', unit: 'm/s',
      sampled: Array.from({ length: 41 }, (_, i) => [i / 40, GHIA.reduce((best, g) => (Math.abs(g[0] - i / 40) < Math.abs(best[0] - i / 40) ? g : best))[1] * 0.97]),
      reference: GHIA, reference_label: 'Ghia et al. 1982',
    }],
  },
};

/**
 * Runs in the page: every visible element with its own text whose colour has a
 * contrast below 4.5:1 against the first opaque background behind it.
 */
function contrastAudit() {
  const parse = (c) => {
    const m = c.match(/rgba?\(([^)]+)\)/);
    if (!m) return null;
    const [r, g, b, a = 1] = m[1].split(/[ ,/]+/).filter(Boolean).map(Number);
    return { r, g, b, a };
  };
  const lum = ({ r, g, b }) => {
    const f = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
    return 0.2126 * f(r) + 0.7152 * f(g) + 0.0722 * f(b);
  };
  const background = (el) => {
    for (let e = el; e; e = e.parentElement) {
      const c = parse(getComputedStyle(e).backgroundColor);
      if (c && c.a > 0.9) return c;
    }
    return { r: 255, g: 255, b: 255, a: 1 };
  };
  const bad = [];
  for (const el of document.querySelectorAll('body *')) {
    if (!el.checkVisibility || !el.checkVisibility()) continue;
    if (['SCRIPT', 'STYLE', 'CANVAS', 'OPTION'].includes(el.tagName)) continue;
    const ownText = [...el.childNodes].some((n) => n.nodeType === 3 && n.textContent.trim());
    if (!ownText) continue;
    const fg = parse(getComputedStyle(el).color);
    const bg = background(el);
    const l1 = lum(fg), l2 = lum(bg);
    const ratio = (Math.max(l1, l2) + 0.05) / (Math.min(l1, l2) + 0.05);
    if (ratio < 4.5) bad.push(`${el.tagName.toLowerCase()}${el.id ? '#' + el.id : ''} "${el.textContent.trim().slice(0, 30)}" ${ratio.toFixed(2)}:1`);
  }
  return bad;
}

// ---- the test ------------------------------------------------------------------
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'tait-ui-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: CHROMIUM, headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  viewport: { width: 1280, height: 800 },
});
const page = context.pages()[0] || (await context.newPage());
const pageErrors = [];
page.on('pageerror', (e) => pageErrors.push(e.message));

const seen = { deletes: 0, authOk: 0, unauth: 0, wsUrls: [], checks: 0 };
let jobStatus = 'running';
let failJobs = false;
const resetJob = () => { jobStatus = 'running'; };

// REST + static files.
await page.route(`${ORIGIN}/**`, async (route) => {
  const req = route.request();
  const url = new URL(req.url());
  const p = url.pathname;
  const json = (status, body, type = 'application/json') => route.fulfill({ status, contentType: type, body: JSON.stringify(body) });
  if (p === '/' || p.startsWith('/app/')) {
    const name = p === '/' ? 'index.html' : p.slice(5);
    const file = name === 'case.schema.json' ? path.join(repo, 'api', name) : path.join(repo, 'web', name);
    if (!fs.existsSync(file)) return route.fulfill({ status: 404, body: 'no' });
    const types = { '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.json': 'application/json' };
    return route.fulfill({ status: 200, contentType: types[path.extname(file)] || 'application/octet-stream', body: fs.readFileSync(file) });
  }
  if (req.headers().authorization !== `Bearer ${TOKEN}`) {
    seen.unauth++;
    return json(401, { type: 'urn:tait:problem:unauthorized', title: 'Unauthorized', status: 401 }, 'application/problem+json');
  }
  seen.authOk++;
  if (p === '/jobs' && failJobs) return json(500, { type: 'urn:tait:problem:internal', title: 'Internal error', status: 500 }, 'application/problem+json');
  if (p === '/jobs') return json(200, { jobs: [statusInfo(jobStatus)], numberMatched: 1, links: [] });
  if (p === `/jobs/${JOB}` && req.method() === 'DELETE') { seen.deletes++; jobStatus = 'dismissed'; return json(200, statusInfo('dismissed')); }
  if (p === `/jobs/${JOB}`) return json(200, statusInfo(jobStatus));
  if (p === `/jobs/${JOB}/results`) {
    return json(200, { jobID: JOB, status: 'successful', files: [
      { name: 'summary.json', href: `/jobs/${JOB}/results/summary.json`, type: 'application/json', size: 900 },
      { name: 'residuals.csv', href: `/jobs/${JOB}/results/residuals.csv`, type: 'text/csv', size: 1200 }] });
  }
  if (p === `/jobs/${JOB}/results/summary.json`) return json(200, SUMMARY);
  if (p === `/jobs/${JOB}/snapshots`) {
    return json(200, { snapshots: [0, 1, 2].map((i) => ({ index: i, step: 500 * i, time: 0.5 * i, href: `/jobs/${JOB}/snapshots/${i}` })) });
  }
  const m = /^\/jobs\/[^/]+\/snapshots\/(\d+)$/.exec(p);
  if (m) {
    if (url.searchParams.get('max_points') !== '100000') return json(400, { title: 'max_points missing' });
    const { frame } = cavityFrame(0, 500 * Number(m[1]), 20);
    return route.fulfill({ status: 200, contentType: 'application/octet-stream', body: frame });
  }
  if (p === '/cases') return json(200, { cases: [{ name: 'heat_plate', description: 'plate', href: '/cases/heat_plate' }] });
  if (p === '/cases/heat_plate') return json(200, JSON.parse(fs.readFileSync(path.join(repo, 'cases', 'heat_plate.json'), 'utf8')));
  if (p === '/cases/check') {
    seen.checks++;
    return json(422, { type: 'urn:tait:problem:invalid-case', title: 'The case is invalid', status: 422, detail: 'x',
      errors: [{ path: 'physics.heat.material.conductivity', message: 'must be > 0, got -1' }] }, 'application/problem+json');
  }
  return json(404, { type: 'urn:tait:problem:not-found', title: 'not found', status: 404 });
});

// The stream: each connection is scripted by the test through `connections`.
const connections = [];
await page.routeWebSocket(/\/jobs\/.*\/stream/, (ws) => {
  seen.wsUrls.push(ws.url());
  connections.push(ws);
});

const waitFor = async (fn, what, ms = 10000) => {
  const t = Date.now();
  while (Date.now() - t < ms) {
    const v = await fn();
    if (v) return v;
    await page.waitForTimeout(100);
  }
  ok(false, what, 'timed out');
  return null;
};
const js = () => page.evaluate(() => JSON.parse(JSON.stringify(window.taitState.job, (k, v) => (k === 'stream' ? undefined : v))));

try {
  // 1. 401 → token panel → token stored and used.
  await page.goto(`${ORIGIN}/#/`);
  await waitFor(() => page.isVisible('#token-panel'), 'token panel after 401');
  ok(await page.isVisible('#token-panel'), '401 shows the token field');
  await page.fill('#token-input', TOKEN);
  await page.click('#token-save');
  await waitFor(() => page.$(`#jobs-body tr[data-job="${JOB}"]`), 'job list with the token');
  ok(await page.evaluate(() => localStorage.getItem('tait-token')) === TOKEN, 'token stored in localStorage tait-token');
  const eta = await page.textContent(`#jobs-body tr[data-job="${JOB}"] td:nth-child(4)`);
  ok(eta.trim() === '1 min 15 s', 'job list ETA from metrics.eta_seconds', eta);

  await page.focus(`#jobs-body tr[data-job="${JOB}"] a.case-link`);
  await page.waitForTimeout(2600); // one poll
  ok(await page.evaluate(() => document.activeElement?.classList.contains('case-link')), 'a poll of the job list keeps the keyboard focus');

  failJobs = true;
  await waitFor(() => page.$('#jobs-table.stale'), 'job list marked stale when a poll fails', 6000);
  ok(/as of \d\d:\d\d:\d\d/.test(await page.textContent('#jobs-info')), 'a failed poll says the rows are "as of" their time', await page.textContent('#jobs-info'));
  failJobs = false;
  await waitFor(async () => !(await page.$('#jobs-table.stale')), 'job list current again', 6000);

  // 2. Job page: stream URL, snapshot with kind, 100 000 points.
  await page.click(`#jobs-body tr[data-job="${JOB}"] a`);
  const ws1 = await waitFor(() => connections[0], 'first WebSocket');
  const u1 = new URL(seen.wsUrls[0]);
  ok(u1.searchParams.get('format') === 'binary' && u1.searchParams.get('max_points') === '100000' && u1.searchParams.get('access_token') === TOKEN && !u1.searchParams.has('since'),
    'stream URL: format=binary, max_points=100000, access_token, no since', u1.search);
  let seq = 100;
  ws1.send(JSON.stringify({ type: 'status', job: JOB, seq: ++seq, data: statusInfo('running') }));
  ws1.send(JSON.stringify({ type: 'residuals', job: JOB, seq: ++seq, data: { history: true, columns: ['step', 'time', 'dt', 'a', 'b'], rows: Array.from({ length: 10 }, (_, i) => [i * 10, i, 1e-3, 10 ** -i, 0]) } }));
  ws1.send(JSON.stringify({ type: 'residuals', job: JOB, seq: ++seq, data: { columns: ['step', 'time', 'dt', 'a', 'b'], rows: [[100, 10, 1e-3, 1e-10, 1e-3]] } }));
  const big = cavityFrame(++seq, 400, 317); // 100 489 points
  ws1.send(big.frame);
  ws1.send(JSON.stringify({ type: 'progress', job: JOB, seq: ++seq, data: { progress: 41, metrics: { step: 410, simulated_time: 0.41, dt: 1e-3, dt_limit: 'viscous', eta_seconds: 70, particle_steps_per_second: 2.6e5 } } }));
  let j = await waitFor(async () => { const s = await js(); return s.drawnPoints === big.n && s.residualPoints === 11 ? s : null; }, 'snapshot drawn and residuals');
  ok(j && j.drawnPoints === big.n, `all ${big.n} points drawn`, `renderer ${await page.evaluate(() => window.taitDebug.renderer)}`);
  ok(j && j.residualPoints === 11, 'residual history + live row', String(j?.residualPoints));
  ok(j && j.snapshot.hasKind && j.snapshot.range[1] <= 1.01 && j.snapshot.range[0] >= 0, 'colour range from fluid particles only (walls excluded)', JSON.stringify(j?.snapshot.range));
  ok((await page.textContent('#colorbar-label')) === 'speed (m/s)', 'colour bar labelled with the unit', await page.textContent('#colorbar-label'));
  ok((await page.textContent('#dt')).includes('viscous'), 'Δt shows dt_limit', await page.textContent('#dt'));
  ok((await page.textContent('#eta')).trim() === '1 min 10 s', 'ETA from progress', await page.textContent('#eta'));
  ok((await page.title()) === 'lid_driven_cavity · running — Tait', 'title "<case> · <status> — Tait"', await page.title());
  const ms = await page.evaluate(() => {
    const c = document.getElementById('canvas');
    // Time ten redraws of the 100 000 points through the view's own draw (zoom calls it).
    const t0 = performance.now();
    for (let i = 0; i < 10; i++) c.dispatchEvent(new KeyboardEvent('keydown', { key: i % 2 ? '+' : '-', bubbles: true }));
    return new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => resolve((performance.now() - t0) / 2))));
  });
  ok(ms < 200, '100 000 points redraw within a frame or two', `${ms.toFixed(1)} ms per frame`);
  await page.check('#hide-walls');
  j = await waitFor(async () => { const s = await js(); return s.drawnPoints === big.n - big.walls ? s : null; }, 'hide walls');
  ok(j && j.drawnPoints === big.n - big.walls, 'hide walls removes the wall particles', `${j?.drawnPoints}`);
  await page.selectOption('#field-select', 'p');
  ok((await page.textContent('#colorbar-label')) === 'p (Pa)', 'field select changes the colour bar', await page.textContent('#colorbar-label'));
  j = await js();
  ok(j.snapshot.range[0] >= 0, 'pressure range without the walls\' −1000 Pa', JSON.stringify(j.snapshot.range));

  // 3. score, lagged.
  ws1.send(JSON.stringify({ ...SCORE, seq: ++seq }));
  ws1.send(JSON.stringify({ type: 'lagged', job: JOB, seq: ++seq, data: { missed: 7, source: 'client', reason: 'slow reader' } }));
  ws1.send(JSON.stringify({ type: 'log', job: JOB, seq: ++seq, data: { message: 'resumed at step 400' } }));
  await waitFor(() => page.isVisible('#score-panel'), 'score panel');
  const scoreText = await page.$$eval('#score-errors li', (lis) => lis.map((l) => l.textContent));
  ok(scoreText.join('|') === 'ghia_u_rel_l2: 1.235e-2|ghia_v_rel_l2: 9.877e-4', 'score errors, 4 significant digits', scoreText.join('|'));
  const fig = await page.$eval('#score-profiles figure', (f) => ({ ...f.dataset }));
  ok(fig.referencePoints === '17' && fig.referenceLabel === 'Ghia et al. 1982', 'profile with Ghia reference markers', JSON.stringify(fig));
  await waitFor(() => page.$('#notices li[data-kind="lagged"]'), 'lagged notice');
  ok((await page.textContent('#notices li[data-kind="lagged"]')).includes('lagged: missed 7 (client)'), 'lagged notice text');
  await page.click('#log-panel summary');
  ok((await page.textContent('#log-list')).includes('resumed at step 400'), 'log messages listed under Server log');
  await page.screenshot({ path: path.join(SHOTS, 'contract_live.png'), fullPage: true });

  // 4. Connection lost: stale status, banner, since= on reconnect, reset notice.
  ws1.close({ code: 1011, reason: 'test drop' });
  await waitFor(() => page.isVisible('#conn-banner'), 'reconnecting banner');
  const staleText = await page.textContent('#status');
  ok(/^running \(as of \d\d:\d\d:\d\d, reconnecting\)$/.test(staleText), 'stale status while disconnected', staleText);
  ok((await page.title()).includes('reconnecting'), 'title marks the status stale', await page.title());
  ok(await page.isDisabled('#stop-button'), 'stop disabled while the status is stale');
  ok((await page.textContent('#conn-banner')).includes('reconnecting…'), 'banner says reconnecting…');
  await page.screenshot({ path: path.join(SHOTS, 'contract_reconnecting.png'), fullPage: true });
  const ws2 = await waitFor(() => connections[1], 'second WebSocket', 5000);
  const u2 = new URL(seen.wsUrls[1]);
  ok(u2.searchParams.get('since') === String(seq), 'reconnect asks since=<last seq>', u2.search);
  ws2.send(JSON.stringify({ type: 'reset', job: JOB, seq: 5000, data: { since: seq, oldest: 4000, reason: 'server restarted' } }));
  ws2.send(JSON.stringify({ type: 'status', job: JOB, seq: 5001, data: statusInfo('running', { message: 'resumed at step 400' }) }));
  ws2.send(JSON.stringify({ type: 'residuals', job: JOB, seq: 5002, data: { history: true, columns: ['step', 'time', 'dt', 'a', 'b'], rows: [[1, 0, 1e-3, 1, 1]] } }));
  j = await waitFor(async () => { const s = await js(); return !s.stale && s.reconnects === 1 && s.residualPoints === 1 ? s : null; }, 'recovered');
  ok(j && !j.stale && j.reconnects === 1, 'status current again, reconnects = 1');
  ok(j && j.residualPoints === 1, 'history:true replaces the residuals');
  ok((await page.textContent('#status')) === 'running', 'status text current', await page.textContent('#status'));
  ok(!(await page.isVisible('#conn-banner')), 'banner gone');
  ok((await page.textContent('#notices')).includes('reset: server restarted'), 'reset notice');

  // 5. A requeued end is not the end; a final end is.
  ws2.send(JSON.stringify({ type: 'end', job: JOB, seq: 5003, data: { status: 'accepted', message: 'queued again', requeued: true, summary: null } }));
  ws2.close({ code: 1001, reason: 'shutdown' });
  const ws3 = await waitFor(() => connections[2], 'reconnect after a requeued end', 5000);
  ok(!!ws3 && new URL(seen.wsUrls[2]).searchParams.get('since') === '5003', 'reconnects after a requeued end with since=5003');
  jobStatus = 'successful';
  ws3.send(JSON.stringify({ type: 'status', job: JOB, seq: 6001, data: statusInfo('successful', { progress: 100 }) }));
  ws3.send(JSON.stringify({ type: 'end', job: JOB, seq: 6002, data: { status: 'successful', message: 'completed', requeued: false, summary: SUMMARY } }));
  ws3.close({ code: 1000, reason: 'job ended' });
  await waitFor(() => page.isVisible('#replay-slider'), 'replay slider');
  const sum = await page.$$eval('#summary-errors li', (lis) => lis.map((l) => l.textContent));
  ok(sum.join('|') === 'ghia_u_rel_l2: 1.235e-2|ghia_v_rel_l2: 9.877e-4', 'summary errors printed', sum.join('|'));
  ok((await page.textContent('#summary-sha')) === 'ab'.repeat(32), 'case_sha256 shown');
  ok((await page.$$('#downloads a')).length === 2, 'download links for every result file');
  const href = await page.getAttribute('#downloads a[data-name="summary.json"]', 'href');
  ok(href.includes(`access_token=${TOKEN}`), 'download links carry access_token', href);
  await page.focus('#replay-slider');
  await page.keyboard.press('Home');
  j = await waitFor(async () => { const s = await js(); return s.snapshot?.source === 'replay' && s.snapshot.step === 0 ? s : null; }, 'replay frame 0');
  ok(!!j, 'replay slider (keyboard) loads snapshot 0 through the same decoder', j && `step ${j.snapshot.step}, ${j.drawnPoints} points`);
  await page.keyboard.press('ArrowRight');
  j = await waitFor(async () => { const s = await js(); return s.snapshot?.step === 500 ? s : null; }, 'replay frame 1');
  ok(!!j, 'ArrowRight loads snapshot 1');
  await page.waitForTimeout(1200);
  ok(connections.length === 3, 'no reconnect after the final end', `${connections.length} connections`);
  ok((await page.title()) === 'lid_driven_cavity · successful — Tait', 'final title', await page.title());
  await page.screenshot({ path: path.join(SHOTS, 'contract_done.png'), fullPage: true });

  // 6. Dismiss asks first.
  await page.click('#dismiss-button');
  ok(await page.isVisible('#confirm-dialog'), 'dismiss opens a confirmation dialog');
  await page.click('#confirm-no');
  ok(seen.deletes === 0 && !(await page.isVisible('#confirm-dialog')), 'cancel sends nothing');
  await page.click('#dismiss-button');
  await page.click('#confirm-yes');
  await waitFor(() => seen.deletes === 1, 'DELETE sent');
  ok(seen.deletes === 1, 'confirm sends DELETE /jobs/{id}');

  // 7. Submit page: client-side schema errors and the server's, at their paths.
  await page.click('#nav-submit');
  await waitFor(async () => (await page.inputValue('#case-editor')).includes('heat_plate'), 'case loaded');
  const doc = JSON.parse(await page.inputValue('#case-editor'));
  doc.resolution.nx = -3;
  doc.kernel.typo = 1;
  doc.physics.heat.edges.top = { temperature: 'hot' };
  await page.fill('#case-editor', JSON.stringify(doc, null, 2));
  await page.click('#check-button');
  await waitFor(() => seen.checks === 1 && page.$('#case-errors li[data-source="server"]'), 'check answered');
  const errs = await page.$$eval('#case-errors li', (lis) => lis.map((l) => `${l.dataset.source}:${l.dataset.path}`));
  for (const want of ['client:resolution.nx', 'client:kernel.typo', 'client:physics.heat.edges.top.temperature', 'server:physics.heat.material.conductivity']) {
    ok(errs.includes(want), `error shown at ${want}`, errs.join(', '));
  }
  await page.click('#case-errors li[data-path="physics.heat.edges.top.temperature"] button.path');
  const sel = await page.evaluate(() => {
    const e = document.getElementById('case-editor');
    return { start: e.selectionStart, top: e.value.indexOf('"top"'), text: e.value.slice(e.selectionStart, e.selectionEnd), focused: document.activeElement === e };
  });
  ok(sel.focused && sel.text === '"temperature"' && sel.start > sel.top, 'clicking an error path selects that field in the editor', JSON.stringify(sel));
  await page.setViewportSize({ width: 400, height: 800 });
  await page.waitForTimeout(300);
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  ok(overflow <= 1, 'submit page fits 400 px', `${overflow} px overflow`);
  await page.screenshot({ path: path.join(SHOTS, 'contract_submit_narrow.png'), fullPage: true });

  // 8. Keyboard: every control reachable, focus visible.
  resetJob();
  await page.setViewportSize({ width: 1280, height: 800 });
  await page.goto(`${ORIGIN}/#/jobs/${JOB}`);
  const ws4 = await waitFor(() => connections[3], 'job page again');
  ws4.send(JSON.stringify({ type: 'status', job: JOB, seq: 7001, data: statusInfo('running') }));
  ws4.send(cavityFrame(7002, 10, 30).frame);
  await waitFor(async () => (await js()).drawnPoints > 0, 'snapshot on the new page');
  const focusables = [];
  for (let i = 0; i < 25; i++) {
    await page.keyboard.press('Tab');
    focusables.push(await page.evaluate(() => {
      const a = document.activeElement;
      const outline = getComputedStyle(a).outlineStyle;
      return `${a.id || a.tagName.toLowerCase()}${outline === 'none' ? '(no outline)' : ''}`;
    }));
  }
  ok(['stop-button', 'dismiss-button', 'field-select', 'hide-walls', 'zoom-in', 'canvas'].every((id) => focusables.includes(id)) &&
    !focusables.some((f) => f.includes('no outline') && !f.startsWith('body')),
    'Tab reaches the viewer controls with a visible focus ring', focusables.join(' '));

  // Contrast of every visible text against its background (WCAG AA: 4.5:1).
  const lowContrast = await page.evaluate(contrastAudit);
  ok(lowContrast.length === 0, 'text contrast ≥ 4.5:1 on the job page', lowContrast.slice(0, 5).join(' | '));
  await page.click('#nav-submit');
  await page.waitForSelector('#case-editor');
  await page.click('#nav-jobs');
  await waitFor(() => page.$(`#jobs-body tr[data-job="${JOB}"]`), 'job list again');
  const lowList = await page.evaluate(contrastAudit);
  ok(lowList.length === 0, 'text contrast ≥ 4.5:1 on the job list', lowList.slice(0, 5).join(' | '));
  await page.goto(`${ORIGIN}/#/jobs/${JOB}`);
  await waitFor(() => connections[4], 'job page for the 2D renderer check');
  connections.splice(4, 1);

  // 9. The 2D-canvas fallback draws the same points.
  await page.evaluate(() => localStorage.setItem('tait-renderer', '2d'));
  await page.reload();
  const ws5 = await waitFor(() => connections[4], 'job page with the 2D renderer');
  ws5.send(JSON.stringify({ type: 'status', job: JOB, seq: 8001, data: statusInfo('running') }));
  const t2d = Date.now();
  ws5.send(big.frame);
  j = await waitFor(async () => { const s = await js(); return s.drawnPoints === big.n ? s : null; }, '2D fallback draws');
  const renderer = await page.evaluate(() => window.taitDebug.renderer);
  ok(renderer === '2d' && j?.drawnPoints === big.n, '2D fallback draws all 100 000 points', `${renderer}, ${Date.now() - t2d} ms from frame to drawn`);
  await page.screenshot({ path: path.join(SHOTS, 'contract_2d.png') });
  await page.evaluate(() => localStorage.removeItem('tait-renderer'));

  ok(pageErrors.length === 0, 'no script errors', pageErrors.join(' | '));
} catch (err) {
  ok(false, 'test ran to the end', err.stack);
} finally {
  await context.close().catch(() => {});
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
console.log(failures ? `\n${failures} check(s) FAILED` : '\nall checks passed');
console.log(`screenshots in ${SHOTS}`);
process.exit(failures ? 1 : 0);
