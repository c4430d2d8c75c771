// Job page (#/jobs/<id>): the live stream of one job — particles, residuals,
// progress, score — then its summary, result files and snapshot replay.

import { getJson, request, sendJson, withAccessToken, ApiError } from './api.js';
import { JobStream } from './stream.js';
import { decodeBinarySnapshot, fromJsonSnapshot, fieldsOf, fieldValues, fluidRange, zSlices, sliceIndices, pick } from './snapshot.js';
import { ParticleView, cssGradient } from './particles.js';
import { drawResidualPlot, drawProfilePlot, SERIES_COLOURS } from './plots.js';
import { h, fmtError, fmtNumber, fmtDuration, fmtClock, fmtBytes, TERMINAL } from './util.js';

const MAX_NOTICES = 30;

export function renderJobPage(main, state, id) {
  /** Everything tests may look at lives here (window.taitState.job). */
  const job = {
    id,
    caseName: null,
    status: null, // the last status the server told us
    message: null,
    stale: false, // true while disconnected: `status` is only "as of" statusAt
    statusAt: null,
    connected: false,
    seq: null,
    residualPoints: 0,
    residualColumns: [],
    snapshotCount: 0,
    drawnPoints: 0,
    snapshot: null, // {step, time, count, total, fields, hasKind, source: "stream" | "replay"}
    field: null,
    hideWalls: false,
    slice: null, // 3D states: {levels, index, z, count} of the z slice drawn
    progress: null,
    lastScore: null,
    scoreCount: 0,
    summary: null,
    end: null,
    ended: false,
    results: null,
    replay: { available: null, count: 0, index: null, loading: false, error: null },
    reconnects: 0,
    notices: [],
    log: [],
    renderer: null,
  };
  state.job = job;

  // ---- DOM -----------------------------------------------------------------
  const el = {};
  const $ = (tag, attrs, ...kids) => {
    const node = h(tag, attrs, ...kids);
    if (attrs?.id) el[attrs.id] = node;
    return node;
  };

  main.append(
    $('div', { class: 'job-head' },
      $('h1', { id: 'job-title' }, 'Job ', $('span', { class: 'mono' }, id.slice(0, 8))),
      $('div', { class: 'actions' },
        $('button', { id: 'stop-button', type: 'button', class: 'secondary', disabled: true }, 'Stop and keep results'),
        $('button', { id: 'dismiss-button', type: 'button', class: 'danger', disabled: true }, 'Dismiss'))),
    $('p', {},
      'Status: ', $('span', { id: 'status', role: 'status', 'aria-live': 'polite' }, 'connecting…'),
      ' ', $('span', { id: 'status-message', class: 'muted' })),
    $('div', { id: 'conn-banner', class: 'banner', role: 'alert', hidden: true },
      $('span', { id: 'conn-text' }, 'reconnecting…'),
      $('button', { id: 'retry-button', type: 'button', class: 'secondary' }, 'Retry now')),
    $('p', { id: 'action-message', 'aria-live': 'polite', class: 'muted' }),
    $('ul', { id: 'notices', class: 'notices', 'aria-live': 'polite', 'aria-label': 'Stream notices' }),
    $('div', { class: 'job-grid' },
      $('div', {},
        $('section', { class: 'panel', 'aria-labelledby': 'view-heading' },
          $('h2', { id: 'view-heading' }, 'Particles'),
          $('div', { class: 'controls' },
            $('div', { class: 'group' },
              $('label', { for: 'field-select' }, 'Colour by'),
              $('select', { id: 'field-select', name: 'field', disabled: true }, h('option', { value: '' }, '—'))),
            $('div', { class: 'group' },
              $('input', { id: 'hide-walls', type: 'checkbox', name: 'hide-walls' }),
              $('label', { for: 'hide-walls' }, 'Hide walls')),
            $('div', { id: 'slice-group', class: 'group', hidden: true },
              $('label', { for: 'slice-z' }, 'Slice z'),
              $('input', { id: 'slice-z', type: 'range', min: 0, max: 0, step: 1, value: 0 }),
              $('output', { id: 'slice-info', for: 'slice-z', class: 'mono' })),
            $('div', { class: 'group', role: 'group', 'aria-label': 'Zoom' },
              $('button', { id: 'zoom-out', type: 'button', class: 'secondary', 'aria-label': 'Zoom out' }, '−'),
              $('button', { id: 'zoom-in', type: 'button', class: 'secondary', 'aria-label': 'Zoom in' }, '+'),
              $('button', { id: 'zoom-reset', type: 'button', class: 'secondary' }, 'Fit'))),
          $('div', { class: 'viewer' },
            $('canvas', {
              id: 'canvas', tabindex: 0, role: 'img',
              'aria-label': 'Particle view. Arrow keys pan, + and − zoom, 0 fits.',
            }),
            $('div', { id: 'colorbar', class: 'colorbar', role: 'group', 'aria-label': 'Colour scale' },
              $('div', { class: 'bar' }),
              $('span', { id: 'colorbar-hi', class: 'hi mono' }, ''),
              $('span', { id: 'colorbar-label', class: 'title' }, ''),
              $('span', { id: 'colorbar-lo', class: 'lo mono' }, ''))),
          $('p', { id: 'snapshot-info', class: 'muted' }, 'Waiting for a snapshot…'),
          $('div', { id: 'replay-panel', class: 'replay', hidden: true },
            $('label', { for: 'replay-slider' }, 'Snapshot'),
            $('input', { id: 'replay-slider', type: 'range', min: 0, max: 0, step: 1, value: 0 }),
            $('output', { id: 'replay-info', for: 'replay-slider', class: 'mono' }))),
        $('section', { class: 'panel', 'aria-labelledby': 'residual-heading' },
          $('h2', { id: 'residual-heading' }, 'Residuals'),
          $('canvas', { id: 'residual-plot', role: 'img', 'aria-label': 'Residual history, log scale' }),
          $('ul', { id: 'residual-legend', class: 'legend' }))),
      $('div', {},
        $('section', { class: 'panel', 'aria-labelledby': 'progress-heading' },
          $('h2', { id: 'progress-heading' }, 'Progress'),
          $('progress', { id: 'progress-bar', max: 100, value: 0, 'aria-labelledby': 'progress-heading' }),
          $('dl', { class: 'facts' },
            h('dt', {}, 'Progress'), $('dd', { id: 'progress-text' }, '—'),
            h('dt', {}, 'Step'), $('dd', { id: 'step' }, '—'),
            h('dt', {}, 'Simulated time'), $('dd', { id: 'sim-time' }, '—'),
            h('dt', {}, 'Δt (limit)'), $('dd', { id: 'dt' }, '—'),
            h('dt', {}, 'ETA'), $('dd', { id: 'eta' }, '—'),
            h('dt', {}, 'Particle-steps/s'), $('dd', { id: 'rate' }, '—'),
            h('dt', {}, 'Particles'), $('dd', { id: 'particles' }, '—'))),
        $('section', { id: 'score-panel', class: 'panel', hidden: true, 'aria-labelledby': 'score-heading' },
          $('h2', { id: 'score-heading' }, 'Score'),
          $('p', { id: 'score-info', class: 'muted' }),
          $('ul', { id: 'score-errors' }),
          $('div', { id: 'score-profiles', class: 'profiles' })),
        $('details', { id: 'log-panel', class: 'panel' },
          $('summary', {}, 'Server log ', $('span', { id: 'log-count', class: 'muted' }, '(0)')),
          $('ul', { id: 'log-list', class: 'mono log-list' })),
        $('section', { id: 'summary-panel', class: 'panel', hidden: true, 'aria-labelledby': 'summary-heading' },
          $('h2', { id: 'summary-heading' }, 'Summary'),
          $('dl', { id: 'summary', class: 'facts' }),
          $('h2', { style: 'margin-top:.8rem' }, 'Result files'),
          $('ul', { id: 'downloads' }, h('li', { class: 'muted' }, 'loading…'))))),
    $('dialog', { id: 'confirm-dialog', 'aria-labelledby': 'confirm-text' },
      $('p', { id: 'confirm-text' }, 'Dismiss this job? A running job stops and every result file is deleted.'),
      $('div', { class: 'actions' },
        $('button', { id: 'confirm-no', type: 'button', class: 'secondary' }, 'Cancel'),
        $('button', { id: 'confirm-yes', type: 'button', class: 'danger' }, 'Dismiss job'))));

  const grad = el.colorbar.querySelector('.bar');
  grad.style.setProperty('--grad-v', cssGradient('to top'));
  grad.style.setProperty('--grad-h', cssGradient('to right'));

  // ---- particle view ----------------------------------------------------------
  const view = new ParticleView(el.canvas, {
    onDraw: (n) => { job.drawnPoints = n; },
  });
  job.renderer = view.mode;
  let shown = null; // the decoded snapshot on screen
  let latestLive = null; // the newest stream snapshot
  let replayActive = false; // the slider picked an older frame

  function showSnapshot(snap, source) {
    shown = snap;
    const fields = fieldsOf(snap);
    const names = fields.map((f) => f.name);
    // Keep the options in step with what the snapshot carries.
    const current = [...el['field-select'].options].map((o) => o.value).join(',');
    if (current !== names.join(',')) {
      el['field-select'].replaceChildren(...fields.map((f) =>
        h('option', { value: f.name }, f.unit ? `${f.label} (${f.unit})` : f.label)));
    }
    el['field-select'].disabled = fields.length === 0;
    if (!job.field || !names.includes(job.field)) job.field = names.includes('speed') ? 'speed' : names.includes('T') ? 'T' : names[0] || null;
    el['field-select'].value = job.field || '';

    const kind = snap.arrays.kind || null;
    const values = job.field ? fieldValues(snap, job.field) : new Float32Array(snap.count);
    // The colour range spans the whole state, so that every slice of a 3D one shares it.
    const [lo, hi] = fluidRange(values, kind);
    // A 3D state is drawn one z slice at a time (its fluid's planes, walls included).
    const slices = zSlices(snap.arrays.z, kind);
    el['slice-group'].hidden = !slices;
    if (slices) {
      const n = slices.levels.length;
      if (!job.slice || job.slice.levels !== n) job.slice = { levels: n, index: Math.floor(n / 2) };
      const k = Math.min(job.slice.index, n - 1);
      const level = slices.levels[k];
      const idx = sliceIndices(snap.arrays.z, level, slices.half);
      el['slice-z'].max = String(n - 1);
      el['slice-z'].value = String(k);
      el['slice-info'].textContent = `z = ${fmtNumber(level)} m (${k + 1} of ${n})`;
      job.slice = { levels: n, index: k, z: level, count: idx.length };
      view.setData(pick(snap.arrays.x, idx), pick(snap.arrays.y, idx), pick(values, idx), pick(kind, idx), lo, hi);
    } else {
      job.slice = null;
      view.setData(snap.arrays.x, snap.arrays.y, values, kind, lo, hi);
    }
    const unit = fields.find((f) => f.name === job.field)?.unit || '';
    el['colorbar-hi'].textContent = fmtNumber(hi);
    el['colorbar-lo'].textContent = fmtNumber(lo);
    el['colorbar-label'].textContent = unit ? `${job.field} (${unit})` : job.field || '';
    el.canvas.setAttribute('aria-label',
      `Particles at step ${snap.step}, coloured by ${job.field} from ${fmtNumber(lo)} to ${fmtNumber(hi)} ${unit}. Arrow keys pan, + and − zoom, 0 fits.`);
    el['hide-walls'].title = kind ? '' : 'this stream does not flag wall particles';
    el['snapshot-info'].textContent =
      `${source === 'replay' ? 'Replay: ' : ''}step ${snap.step}, t = ${fmtNumber(snap.time)} s, ` +
      `${snap.count.toLocaleString('en')} of ${Number(snap.total).toLocaleString('en')} particles` +
      (kind ? '' : ' (no wall flag in this stream)') +
      (job.slice ? `; slice z = ${fmtNumber(job.slice.z)} m: ${job.slice.count.toLocaleString('en')} drawn` : '');
    job.snapshot = {
      step: snap.step, time: snap.time, count: snap.count, total: snap.total,
      fields: names, hasKind: !!kind, range: [lo, hi], unit, source,
    };
  }

  el['field-select'].addEventListener('change', () => {
    job.field = el['field-select'].value;
    if (shown) showSnapshot(shown, job.snapshot?.source || 'stream');
  });
  el['slice-z'].addEventListener('input', () => {
    if (!job.slice) return;
    job.slice.index = Number(el['slice-z'].value);
    if (shown) showSnapshot(shown, job.snapshot?.source || 'stream');
  });
  el['hide-walls'].addEventListener('change', () => {
    job.hideWalls = el['hide-walls'].checked;
    view.setHideWalls(job.hideWalls);
  });
  el['zoom-in'].addEventListener('click', () => view.zoomBy(1.25));
  el['zoom-out'].addEventListener('click', () => view.zoomBy(0.8));
  el['zoom-reset'].addEventListener('click', () => view.resetView());

  // ---- residuals ------------------------------------------------------------
  let resColumns = [];
  let resRows = [];
  let resFrame = 0;
  function residualSeries() {
    return resColumns.filter((c) => c !== 'step' && c !== 'time' && c !== 'dt');
  }
  function redrawResiduals() {
    if (resFrame) return;
    resFrame = requestAnimationFrame(() => {
      resFrame = 0;
      drawResidualPlot(el['residual-plot'], resColumns, resRows, residualSeries());
    });
  }
  function onResiduals(data) {
    const columns = data.columns || [];
    if (data.history || columns.join(',') !== resColumns.join(',')) {
      resColumns = columns;
      resRows = [];
      el['residual-legend'].replaceChildren(...residualSeries().map((name, i) =>
        h('li', {}, h('span', { class: 'swatch', style: `border-color:${SERIES_COLOURS[i % SERIES_COLOURS.length]}` }), name)));
    }
    for (const row of data.rows || []) {
      // A step not after the last one: the run resumed from a checkpoint and runs those
      // steps again (api/ws-protocol.md); its rows replace the lost session's.
      if (resRows.length && row[0] <= resRows[resRows.length - 1][0]) {
        resRows = resRows.filter((r) => r[0] < row[0]);
      }
      resRows.push(row);
    }
    job.residualPoints = resRows.length;
    job.residualColumns = resColumns;
    redrawResiduals();
  }
  new ResizeObserver(redrawResiduals).observe(el['residual-plot']);

  // ---- status, progress ------------------------------------------------------
  function renderStatus() {
    const s = job.status || 'unknown';
    const statusEl = el.status;
    if (job.stale && job.status) {
      statusEl.textContent = `${s} (as of ${fmtClock(job.statusAt || new Date())}, reconnecting)`;
      statusEl.classList.add('stale');
    } else {
      statusEl.textContent = job.status ? s : 'connecting…';
      statusEl.classList.remove('stale');
    }
    // The figures below are as old as the status: say so while disconnected.
    el['progress-heading'].textContent = job.stale && job.statusAt ? `Progress (as of ${fmtClock(job.statusAt)})` : 'Progress';
    statusEl.dataset.status = s;
    statusEl.dataset.stale = String(job.stale);
    el['status-message'].textContent = job.message ? `— ${job.message}` : '';
    const name = job.caseName || `job ${id.slice(0, 8)}`;
    document.title = job.status ? `${name} · ${job.stale ? `${s} (reconnecting)` : s} — Tait` : `${name} — Tait`;
    el['stop-button'].disabled = job.status !== 'running' || job.stale;
    el['dismiss-button'].disabled = !job.status || job.status === 'dismissed';
  }

  function setStatusInfo(info) {
    if (!info) return;
    job.status = info.status;
    job.message = info.message || null;
    job.statusAt = new Date();
    if (info.case) {
      job.caseName = info.case;
      el['job-title'].replaceChildren(info.case, ' ', h('span', { class: 'mono muted', style: 'font-size:.9rem' }, id));
    }
    if (info.metrics) renderMetrics(info.progress, info.metrics);
    else if (typeof info.progress === 'number') renderMetrics(info.progress, null);
    renderStatus();
    if (info.status === 'dismissed' && finished) {
      // Dismissed after it finished: its files are gone now.
      loadResults();
      el['replay-panel'].hidden = true;
    }
    if (TERMINAL.has(info.status)) finish();
  }

  function renderMetrics(progress, m) {
    if (typeof progress === 'number') {
      const p = job.status === 'successful' ? 100 : progress;
      el['progress-bar'].value = p;
      el['progress-text'].textContent = `${p} %`;
    }
    if (!m) return;
    job.progress = { progress, ...m };
    el.step.textContent = String(m.step ?? '—');
    el['sim-time'].textContent = m.simulated_time !== undefined ? `${fmtNumber(m.simulated_time)} s` : '—';
    el.dt.textContent = m.dt !== undefined ? `${fmtNumber(m.dt)} s (${m.dt_limit || '—'})` : '—';
    el.eta.textContent = job.status === 'running' ? fmtDuration(m.eta_seconds) : '—';
    el.rate.textContent = m.particle_steps_per_second !== undefined ? fmtNumber(m.particle_steps_per_second, 3) : '—';
    if (m.particles) el.particles.textContent = `${m.particles.fluid ?? '?'} fluid, ${m.particles.boundary ?? '?'} boundary`;
  }

  function notice(text, kind) {
    job.notices.push({ text, kind, at: new Date().toISOString() });
    if (job.notices.length > MAX_NOTICES) job.notices.shift();
    el.notices.prepend(h('li', { 'data-kind': kind }, `${fmtClock(new Date())} ${text}`));
    while (el.notices.children.length > 8) el.notices.lastChild.remove();
  }

  // ---- score ---------------------------------------------------------------
  function errorItems(errors) {
    return Object.entries(errors || {}).map(([name, value]) =>
      h('li', { 'data-name': name, 'data-value': String(value) },
        h('span', { class: 'name' }, name), ': ', h('span', { class: 'value' }, fmtError(value))));
  }

  function onScore(data) {
    job.lastScore = data;
    job.scoreCount++;
    el['score-panel'].hidden = false;
    el['score-info'].textContent = `at step ${data.step}, t = ${fmtNumber(data.time)} s`;
    el['score-errors'].replaceChildren(...errorItems(data.errors));
    const profiles = data.profiles || [];
    // Reuse the figures when the set of profiles is unchanged (live updates).
    if (el['score-profiles'].children.length !== profiles.length) {
      el['score-profiles'].replaceChildren(...profiles.map((p, i) => h('figure', { 'data-index': i },
        h('figcaption', {}),
        h('canvas', { class: 'profile-plot', role: 'img' }),
        h('ul', { class: 'legend' }))));
    }
    profiles.forEach((p, i) => {
      const fig = el['score-profiles'].children[i];
      fig.dataset.name = p.name;
      fig.dataset.referencePoints = String((p.reference || []).length);
      fig.dataset.sampledPoints = String((p.sampled || []).length);
      fig.dataset.referenceLabel = p.reference_label || '';
      fig.querySelector('figcaption').textContent = p.name;
      const canvas = fig.querySelector('canvas');
      canvas.setAttribute('aria-label', `${p.name}: sampled ${p.quantity} (line) and ${p.reference_label || 'reference'} (markers)`);
      fig.querySelector('.legend').replaceChildren(
        h('li', {}, h('span', { class: 'swatch', style: `border-color:${SERIES_COLOURS[0]}` }), `sampled (${(p.sampled || []).length})`),
        (p.reference || []).length
          ? h('li', {}, h('span', { class: 'marker', style: `border-color:${SERIES_COLOURS[1]}` }), `${p.reference_label || 'reference'} (${p.reference.length})`)
          : null);
      drawProfilePlot(canvas, p);
    });
  }

  // ---- the end: summary, results, replay ---------------------------------
  let finished = false;
  function renderSummary(summary) {
    job.summary = summary;
    el['summary-panel'].hidden = false;
    const rows = [];
    const add = (label, value, idAttr) => rows.push(h('dt', {}, label), h('dd', { id: idAttr }, value));
    add('Job status', job.status || '—', 'summary-job-status');
    if (summary) {
      add('Run status', summary.status ?? '—', 'summary-status');
      add('Reason', summary.reason ?? job.message ?? '—', 'summary-reason');
      add('Errors', Object.keys(summary.errors || {}).length
        ? h('ul', { id: 'summary-errors' }, errorItems(summary.errors))
        : h('span', { id: 'summary-errors' }, 'none'), null);
      add('Steps', String(summary.steps ?? '—'), 'summary-steps');
      add('Wall time', summary.wall_seconds !== undefined ? `${fmtNumber(summary.wall_seconds)} s` : '—', 'summary-wall');
      add('Particle-steps/s', fmtNumber(summary.particle_steps_per_second, 3), 'summary-rate');
      if (summary.provenance?.case_sha256) add('Case SHA-256', h('code', {}, summary.provenance.case_sha256), 'summary-sha');
      if (summary.provenance?.continued_from) add('Continued from', summary.provenance.continued_from.source || '', 'summary-continued');
    } else {
      add('Message', job.message || '—', 'summary-reason');
      rows.push(h('dt', {}, 'Summary'), h('dd', { id: 'summary-none' }, 'no summary.json for this job'));
    }
    el.summary.replaceChildren(...rows);
  }

  async function loadResults() {
    try {
      const res = await getJson(`/jobs/${encodeURIComponent(id)}/results`);
      if (!alive) return;
      job.results = res.files || [];
      el.downloads.replaceChildren(...job.results.map((f) => h('li', {},
        h('a', { href: withAccessToken(f.href), download: f.name.split('/').pop(), 'data-name': f.name, type: f.type },
          f.name), ` `, h('span', { class: 'muted' }, `${f.type || ''}, ${fmtBytes(f.size)}`))));
      if (!job.results.length) el.downloads.replaceChildren(h('li', { class: 'muted' }, 'no files'));
      // A final `end` without a summary: read summary.json itself.
      if (!job.summary && job.results.some((f) => f.name === 'summary.json')) {
        const s = await getJson(`/jobs/${encodeURIComponent(id)}/results/summary.json`).catch(() => null);
        if (s && alive) renderSummary(s);
      }
    } catch (err) {
      job.results = [];
      el.downloads.replaceChildren(h('li', { class: 'muted' },
        job.status === 'dismissed' ? 'none: a dismissed job keeps no files' : `could not list the files: ${err.message}`));
    }
  }

  async function loadReplayList() {
    try {
      const list = await getJson(`/jobs/${encodeURIComponent(id)}/snapshots`);
      if (!alive) return;
      const snaps = list.snapshots || [];
      job.replay.available = snaps.length > 0;
      job.replay.count = snaps.length;
      job.replay.list = snaps;
      if (!snaps.length) return;
      const slider = el['replay-slider'];
      slider.max = String(snaps.length - 1);
      slider.value = String(snaps.length - 1);
      job.replay.index = snaps.length - 1;
      el['replay-panel'].hidden = false;
      replayLabel(snaps.length - 1);
    } catch (err) {
      job.replay.available = false;
      job.replay.error = err instanceof ApiError && err.status === 404 ? 'not offered (404)' : err.message;
      el['replay-panel'].hidden = true;
    }
  }

  function replayLabel(i) {
    const s = job.replay.list?.[i];
    if (!s) return;
    const text = `${i + 1}/${job.replay.count}: step ${s.step}, t = ${fmtNumber(s.time)} s`;
    el['replay-info'].textContent = text;
    el['replay-slider'].setAttribute('aria-valuetext', text);
  }

  let replayTimer = 0;
  let replayController = null;
  el['replay-slider'].addEventListener('input', () => {
    const i = Number(el['replay-slider'].value);
    replayLabel(i);
    clearTimeout(replayTimer);
    replayTimer = setTimeout(() => loadReplayFrame(i), 60); // coalesce a held arrow key
  });

  async function loadReplayFrame(i) {
    const s = job.replay.list?.[i];
    if (!s) return;
    replayController?.abort();
    replayController = new AbortController();
    job.replay.loading = true;
    try {
      const sep = s.href.includes('?') ? '&' : '?';
      const res = await request(`${s.href}${sep}max_points=100000`, { signal: replayController.signal });
      const snap = decodeBinarySnapshot(await res.arrayBuffer());
      if (!alive) return;
      replayActive = i !== job.replay.count - 1 || !latestLive;
      job.replay.index = i;
      job.replay.loaded = (job.replay.loaded || 0) + 1;
      showSnapshot(snap, 'replay');
    } catch (err) {
      if (err.name !== 'AbortError') {
        job.replay.error = err.message;
        el['action-message'].textContent = `Could not load snapshot ${i}: ${err.message}`;
      }
    } finally {
      job.replay.loading = false;
    }
  }

  function finish() {
    if (finished) return;
    finished = true;
    job.ended = true;
    el.eta.textContent = '—';
    if (!job.summary) renderSummary(job.end?.summary ?? null);
    loadResults();
    loadReplayList();
  }

  // ---- the stream ------------------------------------------------------------
  function onMessage(msg) {
    job.seq = stream?.lastSeq ?? msg.seq ?? job.seq; // (no stream yet: an injected message)
    const d = msg.data || {};
    switch (msg.type) {
      case 'status':
        setStatusInfo(d);
        break;
      case 'progress':
        renderMetrics(d.progress, d.metrics);
        break;
      case 'residuals':
        onResiduals(d);
        break;
      case 'snapshot': // format=json
        onSnapshot(fromJsonSnapshot(msg));
        break;
      case 'score':
        onScore(d);
        break;
      case 'log':
        job.log.push(d);
        if (job.log.length > 50) job.log.shift();
        el['log-list'].append(h('li', { 'data-level': d.level || 'info' }, `${fmtClock(new Date())} ${d.level ? `[${d.level}] ` : ''}${d.message}`));
        while (el['log-list'].children.length > 50) el['log-list'].firstChild.remove();
        el['log-count'].textContent = `(${job.log.length})`;
        if (d.level === 'warn') notice(`server: ${d.message}`, 'log');
        break;
      case 'lagged':
        notice(`lagged: missed ${d.missed} (${d.source})${d.reason ? ` — ${d.reason}` : ''}`, 'lagged');
        break;
      case 'reset':
        notice(`reset: ${d.reason || 'the stream restarted'}`, 'reset');
        break;
      case 'end':
        job.end = d;
        if (d.requeued) {
          notice('the server is restarting: this job was put back in the queue and resumes from its checkpoint', 'requeued');
          if (d.status) { job.status = d.status; job.message = d.message || job.message; renderStatus(); }
        } else if (d.shutdown) {
          notice('the server is shutting down; reconnecting after its restart', 'shutdown');
          if (d.status) { job.status = typeof d.status === 'string' ? d.status : d.status.status; renderStatus(); }
        } else {
          job.status = d.status || job.status;
          job.message = d.message ?? job.message;
          job.summary = null;
          renderStatus();
          renderSummary(d.summary ?? null); // the end's summary is authoritative
          finish();
        }
        break;
      default:
        job.log.push({ message: `unknown message type ${msg.type}` });
    }
  }

  function onSnapshot(snap) {
    job.seq = stream?.lastSeq ?? snap.seq ?? job.seq;
    job.snapshotCount++;
    latestLive = snap;
    if (!replayActive) showSnapshot(snap, 'stream');
  }

  function onState(s) {
    job.connected = s.connected;
    job.reconnects = s.reconnects;
    if (s.reconnecting) {
      if (!job.stale) {
        job.stale = true;
        notice(`connection lost (code ${s.closedCode ?? '—'}); reconnecting`, 'disconnect');
      }
      el['conn-banner'].hidden = false;
      el['conn-text'].textContent = `reconnecting… (attempt ${s.attempt}, next try in ${(s.delay / 1000).toFixed(1)} s)`;
    } else if (s.connected) {
      if (job.stale) notice(`reconnected (since=${s.lastSeq ?? '—'})`, 'reconnected');
      job.stale = false;
      el['conn-banner'].hidden = true;
    } else if (s.ended) {
      el['conn-banner'].hidden = true;
      job.stale = false;
    }
    renderStatus();
  }

  let alive = true;
  let stream = null;
  el['retry-button'].addEventListener('click', () => stream?.retryNow());

  // Look the job up over REST first: an unknown id (404) must not loop
  // reconnecting, and a 401 brings up the token field. Other failures (the
  // server is down) are retried.
  let lookupTimer = 0;
  function lookUp() {
    getJson(`/jobs/${encodeURIComponent(id)}`).then((info) => {
      if (!alive) return;
      setStatusInfo(info);
      stream = new JobStream(id, { onMessage, onSnapshot, onState });
    }).catch((err) => {
      if (!alive) return;
      job.error = err.message;
      if (err.status === 404) {
        el.status.textContent = 'no such job';
        document.title = 'Job not found — Tait';
      } else if (err.status === 401) {
        el.status.textContent = 'an API token is needed';
      } else {
        el.status.textContent = `server unavailable (${err.message}); retrying`;
        lookupTimer = setTimeout(lookUp, 3000);
      }
    });
  }
  lookUp();

  // ---- actions -------------------------------------------------------------
  el['stop-button'].addEventListener('click', async () => {
    el['stop-button'].disabled = true;
    try {
      const info = await sendJson('POST', `/jobs/${encodeURIComponent(id)}/stop`);
      el['action-message'].textContent = info?.message || 'stopping…';
    } catch (err) {
      el['action-message'].textContent = `Stop failed: ${err.message}`;
      renderStatus();
    }
  });
  el['dismiss-button'].addEventListener('click', () => el['confirm-dialog'].showModal());
  el['confirm-no'].addEventListener('click', () => el['confirm-dialog'].close());
  el['confirm-yes'].addEventListener('click', async () => {
    el['confirm-dialog'].close();
    try {
      const info = await sendJson('DELETE', `/jobs/${encodeURIComponent(id)}`);
      el['action-message'].textContent = 'Dismissed.';
      if (info?.status) setStatusInfo(info);
    } catch (err) {
      el['action-message'].textContent = `Dismiss failed: ${err.message}`;
    }
  });

  // Test and debugging hooks: feed synthetic messages as if the stream sent them.
  window.taitDebug = {
    injectMessage: (msg) => onMessage(msg),
    injectSnapshot: (buffer) => onSnapshot(decodeBinarySnapshot(buffer)),
    renderer: view.mode,
  };

  return () => {
    alive = false;
    clearTimeout(lookupTimer);
    stream?.close();
    view.destroy();
    clearTimeout(replayTimer);
    replayController?.abort();
    if (window.taitDebug) delete window.taitDebug;
  };
}
