// End-to-end browser test of the Tait web front end.
//
//   node live_view.mjs <base_url> <screenshot_dir>
//
// Drives /usr/bin/chromium (CHROMIUM to override) through playwright-core:
//   1. opens <base>/ (the page), submits heat_plate from the Submit page, waits
//      for particles, residuals and `successful`, downloads summary.json;
//   2. submits a short lid_driven_cavity (run.t_end edited down, TAIT_CAVITY_T_END,
//      default 3 s of simulated time ≈ 30 s on one core), screenshots it running,
//      optionally restarts the server mid-run (TAIT_RESTART_CMD, a shell command)
//      and checks that the page reconnects, then checks the score panel and that
//      the printed error figures equal summary.json's.
// Checks that need server features the server may not have yet (the page at /,
// score messages, the `kind` array, the snapshots endpoint) are reported as
// "SKIPPED: server lacks …" instead of failing.
//
// Exit code 0 when nothing failed, 1 otherwise (the first failure is named).

import { chromium } from 'playwright-core';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const [, , baseArg, shotArg] = process.argv;
if (!baseArg || !shotArg) {
  console.error('usage: node live_view.mjs <base_url> <screenshot_dir>');
  process.exit(2);
}
const BASE = baseArg.replace(/\/+$/, '');
const SHOTS = path.resolve(shotArg);
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const CAVITY_T_END = Number(process.env.TAIT_CAVITY_T_END || '3');
const RESTART_CMD = process.env.TAIT_RESTART_CMD || '';
const TOKEN = process.env.TAIT_TOKEN || '';
fs.mkdirSync(SHOTS, { recursive: true });

// ---- reporting ---------------------------------------------------------------
const results = [];
class Failure extends Error {}
function pass(step, detail = '') {
  results.push({ outcome: 'PASS', step, detail });
  console.log(`PASS     ${step}${detail ? ` — ${detail}` : ''}`);
}
function skip(step, lack, why = `server lacks ${lack}`) {
  results.push({ outcome: 'SKIPPED', step, detail: why });
  console.log(`SKIPPED: ${why} (${step})`);
}
function fail(step, detail) {
  results.push({ outcome: 'FAIL', step, detail });
  console.log(`FAIL     ${step} — ${detail}`);
  throw new Failure(`${step}: ${detail}`);
}
function check(condition, step, detail) {
  if (!condition) fail(step, detail);
}

/** The printed form of an error figure: 4 significant digits, exponent form (as the page prints). */
const fmtError = (v) => (typeof v === 'number' && Number.isFinite(v) ? v.toExponential(3) : String(v));

function authHeaders() {
  return TOKEN ? { Authorization: `Bearer ${TOKEN}` } : {};
}

async function getJson(urlPath) {
  const res = await fetch(`${BASE}${urlPath}`, { headers: authHeaders() });
  if (!res.ok) throw new Error(`GET ${urlPath}: HTTP ${res.status}`);
  return res.json();
}

/** Run a shell command, resolve when the shell exits (background children may live on). */
function runShell(command) {
  return new Promise((resolve, reject) => {
    const child = spawn('/bin/sh', ['-c', command], { stdio: ['ignore', 'inherit', 'inherit'] });
    child.on('error', reject);
    child.on('exit', (code) => (code === 0 ? resolve() : reject(new Error(`exit code ${code}`))));
  });
}

// ---- page helpers --------------------------------------------------------------
let page;

/** A copy of window.taitState.job (plain JSON). */
async function jobState() {
  return page.evaluate(() => {
    const j = window.taitState?.job;
    if (!j) return null;
    const { renderer, stream, ...rest } = j;
    return JSON.parse(JSON.stringify(rest));
  });
}

/** Poll taitState.job until `predicate(job)` holds; fail with `what` after `timeoutMs`. */
async function waitJob(predicate, what, timeoutMs) {
  const deadline = Date.now() + timeoutMs;
  let last = null;
  while (Date.now() < deadline) {
    last = await jobState();
    if (last && predicate(last)) return last;
    await page.waitForTimeout(250);
  }
  const brief = last && {
    status: last.status, stale: last.stale, residualPoints: last.residualPoints, drawnPoints: last.drawnPoints,
    snapshotCount: last.snapshotCount, reconnects: last.reconnects, notices: last.notices.map((n) => n.text).slice(-5),
  };
  fail(what, `timed out after ${timeoutMs / 1000} s; job state: ${JSON.stringify(brief)}`);
}

/** Choose a shipped case on the Submit page, optionally edit it, Check, Submit; returns the job id. */
async function submitCase(name, edit, step) {
  await page.click('#nav-submit');
  await page.waitForFunction((n) => [...document.querySelectorAll('#case-select option')].some((o) => o.value === n), name, { timeout: 15000 });
  await page.selectOption('#case-select', name);
  await page.waitForFunction((n) => {
    try { return JSON.parse(document.querySelector('#case-editor').value).name === n; } catch { return false; }
  }, name, { timeout: 15000 });
  if (edit) {
    const text = await page.inputValue('#case-editor');
    const doc = JSON.parse(text);
    edit(doc);
    await page.fill('#case-editor', JSON.stringify(doc, null, 2));
  }
  const checkedBefore = await page.evaluate(() => window.taitState.submit.checked || 0);
  await page.click('#check-button');
  await page.waitForFunction((n) => (window.taitState.submit.checked || 0) > n, checkedBefore, { timeout: 30000 });
  const errors = await page.$$eval('#case-errors li', (lis) => lis.map((li) => li.textContent));
  check(errors.length === 0, `${step}: Check`, `the page reports errors for the shipped case: ${errors.join(' | ')}`);
  const estimate = await page.textContent('#estimate').catch(() => null);
  check(estimate && estimate.includes('Particles'), `${step}: Check`, 'no cost estimate shown after Check');
  pass(`${step}: Check`, (await page.textContent('#estimate-particles')) + ' particles, estimated ' + (await page.textContent('#estimate-seconds')));
  await page.click('#submit-button');
  await page.waitForFunction(() => /^#\/jobs\/[0-9a-f-]+$/.test(location.hash), null, { timeout: 15000 });
  const id = decodeURIComponent((await page.evaluate(() => location.hash)).slice('#/jobs/'.length));
  pass(`${step}: Submit`, `job ${id}`);
  return id;
}

/** Click the page's download link for `name`, return the file's text. */
async function download(name, step) {
  const link = page.locator(`#downloads a[data-name="${name}"]`);
  await link.waitFor({ timeout: 15000 }).catch(() => fail(step, `no download link for ${name} in #downloads`));
  const [dl] = await Promise.all([page.waitForEvent('download', { timeout: 15000 }), link.click()]);
  const file = await dl.path();
  check(file, step, `the download of ${name} failed: ${await dl.failure()}`);
  return fs.readFileSync(file, 'utf8');
}

/** Compare the error figures printed in `selector` with `errors` (the summary.json values). */
async function comparePrintedErrors(selector, errors, step) {
  const printed = await page.$$eval(`${selector} li[data-name]`, (lis) =>
    Object.fromEntries(lis.map((li) => [li.dataset.name, li.querySelector('.value').textContent.trim()])));
  const names = Object.keys(errors || {});
  for (const n of names) {
    check(n in printed, step, `error ${n} of summary.json is not printed in ${selector} (printed: ${JSON.stringify(printed)})`);
    check(printed[n] === fmtError(errors[n]), step, `${n}: page prints ${printed[n]}, summary.json has ${errors[n]} (${fmtError(errors[n])})`);
  }
  return { printed, names };
}

/**
 * The replay slider of a finished job with a non-empty snapshot list: visible,
 * and (with two or more snapshots) the keyboard moves it and the chosen frame
 * is fetched, decoded and drawn.
 */
async function replayCheck(job, step) {
  check(await page.isVisible('#replay-slider'), `${step}: replay slider`, 'not visible although the job has snapshots');
  if (job.replay.count < 2) {
    // One stored snapshot (the heat plate's direct solve): Home/End do not move the slider, so
    // no `input` event would fire and waiting for a load would race nothing. Fire the slider's
    // `input` itself and require the frame to be fetched, decoded and drawn.
    const loadedBefore = job.replay.loaded || 0;
    await page.dispatchEvent('#replay-slider', 'input');
    job = await waitJob((j) => (j.replay.loaded || 0) > loadedBefore && j.replay.index === 0 && !j.replay.loading,
      `${step}: replay of the one snapshot`, 15000);
    check(job.snapshot.source === 'replay' && job.snapshot.step === job.replay.list[0].step, `${step}: replay slider`,
      `shows step ${job.snapshot.step} from ${job.snapshot.source}, the list's entry is step ${job.replay.list[0].step}`);
    check(job.drawnPoints > 0 && job.snapshot.hasKind, `${step}: replay slider`, 'nothing drawn, or no kind array in the replayed frame');
    pass(`${step}: replay slider`, `its ${job.replay.count} snapshot (step ${job.snapshot.step}) loaded and drawn`);
    return;
  }
  for (const [key, index] of [['Home', 0], ['End', job.replay.count - 1]]) {
    const loadedBefore = job.replay.loaded || 0;
    await page.focus('#replay-slider');
    await page.keyboard.press(key);
    job = await waitJob((j) => (j.replay.loaded || 0) > loadedBefore && j.replay.index === index && !j.replay.loading,
      `${step}: replay slider ${key}`, 15000);
    check(job.snapshot.source === 'replay' && job.snapshot.step === job.replay.list[index].step, `${step}: replay slider`,
      `${key} shows step ${job.snapshot.step}, the list's entry ${index} is step ${job.replay.list[index].step}`);
    check(job.drawnPoints > 0, `${step}: replay slider`, 'nothing drawn');
  }
  pass(`${step}: replay slider`, `${job.replay.count} snapshots; Home and End load steps ${job.replay.list[0].step} and ${job.snapshot.step}`);
}

// ---- the test ------------------------------------------------------------------
async function main() {
  // 0. Where is the page?
  let pageUrl = `${BASE}/`;
  const root = await fetch(`${BASE}/`, { headers: { Accept: 'text/html', ...authHeaders() } });
  const rootType = root.headers.get('content-type') || '';
  if (root.ok && rootType.includes('text/html')) {
    pass('page at /', `GET / (Accept: text/html) → ${rootType}`);
  } else {
    skip('page at /', `GET / → web/index.html for Accept: text/html (got ${root.status} ${rootType})`);
    const alt = await fetch(`${BASE}/app/index.html`, { headers: authHeaders() });
    if (!alt.ok || !(alt.headers.get('content-type') || '').includes('text/html')) {
      fail('page', `neither GET / nor GET /app/index.html serves the page (HTTP ${alt.status}): the server must serve web/ at /app/`);
    }
    pageUrl = `${BASE}/app/index.html`;
  }
  const schemaRes = await fetch(`${BASE}/app/case.schema.json`, { headers: authHeaders() });
  if (schemaRes.ok) pass('schema at /app/case.schema.json');
  else skip('client-side case check', `GET /app/case.schema.json (api/case.schema.json), HTTP ${schemaRes.status}`);

  // A fresh profile per launch. Chromium occasionally dies while starting on a
  // loaded machine: try three times before giving up.
  let userDataDir;
  let context;
  for (let attempt = 1; !context; attempt++) {
    userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'tait-browser-'));
    try {
      context = await chromium.launchPersistentContext(userDataDir, {
        executablePath: CHROMIUM,
        headless: true,
        args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
          '--disable-background-networking', '--disable-component-update', '--disable-sync'],
        viewport: { width: 1280, height: 800 },
        acceptDownloads: true,
      });
    } catch (err) {
      fs.rmSync(userDataDir, { recursive: true, force: true });
      if (attempt >= 3) fail('launch chromium', `${CHROMIUM}: ${String(err.message).split('\n')[0]}`);
      console.log(`  chromium did not start (attempt ${attempt}), retrying`);
    }
  }
  try {
    page = context.pages()[0] || (await context.newPage());
    const pageErrors = [];
    page.on('pageerror', (e) => pageErrors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error' && !/404|Failed to load resource/.test(m.text())) console.log(`  console: ${m.text()}`); });
    if (TOKEN) await page.addInitScript((t) => localStorage.setItem('tait-token', t), TOKEN);

    await page.goto(pageUrl);
    await page.waitForFunction(() => window.taitState && window.taitState.route, null, { timeout: 15000 })
      .catch(() => fail('page loads', 'window.taitState never appeared (the modules did not load?)'));
    check((await page.title()).includes('Tait'), 'page loads', `title is "${await page.title()}"`);
    pass('page loads', pageUrl);

    // 1. heat plate ------------------------------------------------------------
    const heatId = await submitCase('heat_plate', null, 'heat_plate');
    let heat = await waitJob((j) => j.drawnPoints > 0 && (j.residualPoints >= 5 || j.ended) && j.status === 'successful' && !j.stale,
      'heat_plate: particles, residuals, successful', 60000);
    pass('heat_plate: live view', `drawnPoints ${heat.drawnPoints}, residualPoints ${heat.residualPoints}, status ${heat.status}`);
    const heatTitle = await page.title();
    check(heatTitle === 'heat_plate · successful — Tait', 'heat_plate: title', `document.title is "${heatTitle}"`);
    await page.locator('#downloads a[data-name="summary.json"]').waitFor({ timeout: 15000 });
    await page.screenshot({ path: path.join(SHOTS, 'heat_plate.png'), fullPage: true });
    pass('heat_plate: screenshot', path.join(SHOTS, 'heat_plate.png'));

    const heatSummaryText = await download('summary.json', 'heat_plate: download summary.json');
    let heatSummary;
    try { heatSummary = JSON.parse(heatSummaryText); } catch (e) { fail('heat_plate: summary.json', `does not parse: ${e.message}`); }
    check(typeof heatSummary.status === 'string', 'heat_plate: summary.json', 'has no status');
    pass('heat_plate: download summary.json', `status ${heatSummary.status}`);
    await comparePrintedErrors('#summary-errors', heatSummary.errors, 'heat_plate: summary errors printed');
    pass('heat_plate: summary errors printed', Object.entries(heatSummary.errors || {}).map(([k, v]) => `${k}=${fmtError(v)}`).join(', '));

    heat = await jobState();
    if (heat.snapshot?.hasKind) {
      const before = heat.drawnPoints;
      await page.check('#hide-walls');
      const hidden = await waitJob((j) => j.drawnPoints < before, 'hide walls', 10000);
      await page.uncheck('#hide-walls');
      await waitJob((j) => j.drawnPoints === before, 'show walls again', 10000);
      pass('snapshot kind array', `hide walls: ${before} → ${hidden.drawnPoints} points; colour range ${JSON.stringify(hidden.snapshot.range)} from fluid only`);
    } else {
      skip('walls told apart (hide walls)', 'the `kind` array in binary snapshots');
    }

    // Replay of the finished job.
    heat = await waitJob((j) => j.replay.available !== null, 'heat_plate: snapshot list', 15000);
    if (!heat.replay.available) {
      if (/404/.test(heat.replay.error || '')) skip('replay slider', 'GET /jobs/{id}/snapshots (404)');
      else if (heat.replay.error) fail('replay slider', `GET /jobs/{id}/snapshots failed: ${heat.replay.error}`);
      else pass('replay slider', 'the snapshot list is empty: slider hidden');
      check(!(await page.isVisible('#replay-slider')), 'replay slider', 'the slider is visible without snapshots');
    } else {
      await replayCheck(heat, 'heat_plate');
    }

    // 1b. heat cube: a 3D state, drawn one z slice at a time -------------------
    await submitCase('heat_cube', (doc) => { doc.resolution.nx = 8; }, 'heat_cube');
    const cube = await waitJob((j) => j.status === 'successful' && !j.stale && j.drawnPoints > 0 && j.slice && j.snapshot?.step > 0,
      'heat_cube: successful, a z slice drawn', 60000);
    check(await page.isVisible('#slice-z'), 'heat_cube: z slider', 'the z slider is hidden for a 3D job');
    check(cube.slice.levels === 8, 'heat_cube: z slider', `${cube.slice.levels} slices; the 8³ lattice has 8 planes`);
    // One plane: 8 × 8 inner particles and, in the same plane, the ghosts of the four side faces
    // (3 rows each within 2h = 2.6 dx): (8 + 6)² − 64 = 132. The z faces' ghosts lie between planes.
    check(cube.slice.count === 64 + 132, 'heat_cube: z slider', `the slice holds ${cube.slice.count} particles, not 64 + 132`);
    check(cube.drawnPoints === cube.slice.count, 'heat_cube: z slider', `${cube.drawnPoints} drawn, the slice holds ${cube.slice.count}`);
    await page.focus('#slice-z');
    await page.keyboard.press('Home');
    const first = await waitJob((j) => j.slice && j.slice.index === 0, 'heat_cube: slider Home', 10000);
    check(first.slice.z < cube.slice.z && first.drawnPoints === first.slice.count, 'heat_cube: slider Home',
      `slice ${JSON.stringify(first.slice)} after ${JSON.stringify(cube.slice)}`);
    await page.screenshot({ path: path.join(SHOTS, 'heat_cube.png'), fullPage: true });
    pass('heat_cube: z slider', `${cube.slice.levels} planes of ${cube.slice.count} particles; Home → z = ${first.slice.z} m; ${path.join(SHOTS, 'heat_cube.png')}`);

    // 2. cavity ----------------------------------------------------------------
    const cavityId = await submitCase('lid_driven_cavity', (doc) => { doc.run.t_end = CAVITY_T_END; }, 'cavity');
    let cav = await waitJob((j) => j.status === 'running' && !j.stale && j.drawnPoints > 0 && j.residualPoints >= 1 && j.progress,
      'cavity: running with particles and residuals', 120000);
    await page.waitForTimeout(1500);
    await page.screenshot({ path: path.join(SHOTS, 'cavity_running.png'), fullPage: true });
    pass('cavity: running', `step ${cav.progress.step}, ${cav.drawnPoints} points, ${cav.residualPoints} residual rows; ${path.join(SHOTS, 'cavity_running.png')}`);
    const runningTitle = await page.title();
    check(runningTitle === 'lid_driven_cavity · running — Tait', 'cavity: title', `document.title is "${runningTitle}"`);

    if (RESTART_CMD) {
      cav = await waitJob((j) => j.progress && j.progress.progress >= 15, 'cavity: 15 % before the restart', 120000);
      console.log(`  restarting the server at ${cav.progress.progress} %: ${RESTART_CMD}`);
      try { await runShell(RESTART_CMD); } catch (e) { fail('restart', `TAIT_RESTART_CMD failed: ${e.message}`); }
      cav = await waitJob((j) => j.notices.some((n) => n.kind === 'disconnect'), 'restart: the page notices the lost connection', 30000);
      pass('restart: reconnect notice', cav.notices.filter((n) => ['disconnect', 'requeued', 'shutdown'].includes(n.kind)).map((n) => n.text).join(' | '));
      // Recovered: reconnected and current, then connected, or ended for good (a job that
      // resumes near its end can finish, and its stream close, between two polls here).
      cav = await waitJob((j) => j.reconnects >= 1 && !j.stale && (j.connected !== false || j.ended) && ['running', 'successful', 'accepted'].includes(j.status),
        'restart: the page recovers', 120000);
      const statusText = await page.textContent('#status');
      check(!/reconnecting|as of/.test(statusText), 'restart: status current', `#status still says "${statusText}"`);
      pass('restart: recovered', `reconnects ${cav.reconnects}, status "${statusText}", notices: ${cav.notices.slice(-4).map((n) => n.text).join(' | ')}`);
    } else {
      skip('restart robustness', null, 'TAIT_RESTART_CMD is not set: no restart mid-run');
    }

    cav = await waitJob((j) => j.ended && !j.stale && (j.summary || j.status !== 'successful'),
      'cavity: the end', Math.max(300000, CAVITY_T_END * 60000));
    check(cav.status === 'successful', 'cavity: successful', `the job ended ${cav.status}: ${cav.message}` +
      (RESTART_CMD ? ' (after the restart: the server should resume it from its checkpoint)' : ''));
    await page.locator('#downloads a[data-name="summary.json"]').waitFor({ timeout: 15000 });
    await page.waitForTimeout(500);
    await page.screenshot({ path: path.join(SHOTS, 'cavity_done.png'), fullPage: true });
    pass('cavity: finished', `${path.join(SHOTS, 'cavity_done.png')}`);

    cav = await waitJob((j) => j.replay.available !== null, 'cavity: snapshot list', 15000);
    if (cav.replay.available) await replayCheck(cav, 'cavity');
    else if (/404/.test(cav.replay.error || '')) skip('cavity: replay slider', 'GET /jobs/{id}/snapshots (404)');
    const cavSummary = JSON.parse(await download('summary.json', 'cavity: download summary.json'));
    check(typeof cavSummary.status === 'string', 'cavity: summary.json', 'has no status');
    await comparePrintedErrors('#summary-errors', cavSummary.errors, 'cavity: summary errors printed');
    pass('cavity: summary errors printed', Object.entries(cavSummary.errors || {}).map(([k, v]) => `${k}=${fmtError(v)}`).join(', '));

    if (!cav.scoreCount) {
      check(!(await page.isVisible('#score-panel')), 'score panel', 'visible although no score message arrived');
      skip('score panel', '`score` stream messages (the panel stays hidden)');
    } else {
      const figs = await page.$$eval('#score-profiles figure', (fs) => fs.map((f) => ({
        name: f.dataset.name, label: f.dataset.referenceLabel, ref: Number(f.dataset.referencePoints), sampled: Number(f.dataset.sampledPoints),
      })));
      const ghia = figs.filter((f) => /ghia/i.test(f.label || '') && f.ref > 0);
      check(ghia.length > 0, 'score panel', `no profile with Ghia reference points: ${JSON.stringify(figs)}`);
      check(figs.every((f) => f.sampled > 0), 'score panel', `a profile without sampled points: ${JSON.stringify(figs)}`);
      const scoreErrors = cav.lastScore.errors || {};
      const common = Object.keys(cavSummary.errors || {}).filter((n) => n in scoreErrors);
      check(common.length > 0, 'score errors', `no error name in both the score (${Object.keys(scoreErrors)}) and summary.json (${Object.keys(cavSummary.errors || {})})`);
      const shown = {};
      for (const n of common) {
        const text = await page.textContent(`#score-errors li[data-name="${n}"] .value`);
        check(text === fmtError(cavSummary.errors[n]), 'score errors', `${n}: score panel prints ${text}, summary.json has ${fmtError(cavSummary.errors[n])}`);
        shown[n] = text;
      }
      pass('score panel', `${ghia.length} profile(s) with ${ghia.map((f) => f.ref).join('+')} Ghia points; errors ${JSON.stringify(shown)} = summary.json`);
    }

    // 3. job list, filter, narrow layout ---------------------------------------
    await page.click('#nav-jobs');
    await page.waitForFunction((ids) => ids.every((id) => document.querySelector(`#jobs-body tr[data-job="${id}"]`)), [heatId, cavityId], { timeout: 15000 })
      .catch(() => fail('job list', 'the two jobs are not listed'));
    await page.selectOption('#status-filter', 'successful');
    await page.waitForFunction(() => {
      const rows = [...document.querySelectorAll('#jobs-body tr[data-job]')];
      return rows.length > 0 && rows.every((r) => r.querySelector('.status-badge').textContent === 'successful');
    }, null, { timeout: 15000 }).catch(() => fail('job list', 'the status filter does not filter'));
    check((await page.title()) === 'Jobs — Tait', 'job list', `title "${await page.title()}"`);
    pass('job list', 'both jobs listed, status filter works');

    await page.setViewportSize({ width: 400, height: 800 });
    await page.goto(`${pageUrl}#/jobs/${cavityId}`);
    await waitJob((j) => j.ended && j.drawnPoints > 0, 'narrow layout: job page', 30000);
    await page.waitForTimeout(500);
    const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
    await page.screenshot({ path: path.join(SHOTS, 'cavity_narrow.png'), fullPage: true });
    // Name the elements that stick out, so a failure says what to fix.
    const wide = overflow > 1 ? await page.evaluate(() => [...document.querySelectorAll('body *')]
      .filter((e) => e.getBoundingClientRect().right > window.innerWidth + 1 && e.children.length === 0)
      .slice(0, 5)
      .map((e) => `${e.tagName.toLowerCase()}${e.id ? '#' + e.id : ''} "${(e.textContent || '').trim().slice(0, 50)}"`)
      .join(', ')) : '';
    check(overflow <= 1, 'narrow layout', `the page is ${overflow} px wider than a 400 px window; widest: ${wide}`);
    pass('narrow layout', `400 px wide, no horizontal scroll; ${path.join(SHOTS, 'cavity_narrow.png')}`);

    check(pageErrors.length === 0, 'no script errors', pageErrors.join(' | '));
    pass('no script errors');
  } finally {
    await context.close().catch(() => {});
    fs.rmSync(userDataDir, { recursive: true, force: true });
  }
}

let exitCode = 0;
try {
  await main();
} catch (err) {
  exitCode = 1;
  if (!(err instanceof Failure)) {
    results.push({ outcome: 'FAIL', step: 'test', detail: err.stack || String(err) });
    console.log(`FAIL     ${err.stack || err}`);
  }
}
const count = (o) => results.filter((r) => r.outcome === o).length;
console.log(`\n${count('PASS')} passed, ${count('SKIPPED')} skipped, ${count('FAIL')} failed`);
for (const r of results.filter((r) => r.outcome === 'SKIPPED')) console.log(`  SKIPPED: ${r.detail} (${r.step})`);
if (exitCode) console.log(`FAILED: ${results.find((r) => r.outcome === 'FAIL')?.step} — ${results.find((r) => r.outcome === 'FAIL')?.detail}`);
process.exit(exitCode);
