// Job list (#/): GET /jobs?limit=…&status=…, newest first, polled every 2 s.

import { getJson } from './api.js';
import { h, fmtDate, fmtDuration, fmtClock } from './util.js';

const STATUSES = ['all', 'accepted', 'running', 'successful', 'failed', 'dismissed'];
const LIMIT = 100;
const POLL_MS = 2000;

export function renderJobList(main, state) {
  document.title = 'Jobs — Tait';
  const filter = h('select', { id: 'status-filter', name: 'status' },
    STATUSES.map((s) => h('option', { value: s, selected: s === state.jobs.filter }, s)));
  const info = h('p', { id: 'jobs-info', class: 'muted', 'aria-live': 'polite' }, 'Loading…');
  const body = h('tbody', { id: 'jobs-body' });
  let table;
  main.append(
    h('h1', {}, 'Jobs'),
    h('section', { class: 'panel' },
      h('div', { class: 'controls' },
        h('div', { class: 'group' }, h('label', { for: 'status-filter' }, 'Status'), filter),
        h('a', { href: '#/submit', class: 'button', id: 'new-job-link' }, 'Submit a case')),
      info,
      h('div', { class: 'table-wrap' },
        table = h('table', { id: 'jobs-table' },
          h('caption', { class: 'muted', style: 'text-align:left' }, 'Newest first; refreshed every 2 s'),
          h('thead', {}, h('tr', {},
            h('th', { scope: 'col' }, 'Case'),
            h('th', { scope: 'col' }, 'Status'),
            h('th', { scope: 'col' }, 'Progress'),
            h('th', { scope: 'col' }, 'ETA'),
            h('th', { scope: 'col', class: 'hide-narrow' }, 'Created'),
            h('th', { scope: 'col', class: 'hide-narrow' }, 'Job'))),
          body))));

  let timer = 0;
  let stopped = false;
  let controller = null;

  async function refresh() {
    clearTimeout(timer);
    controller?.abort();
    controller = new AbortController();
    const q = new URLSearchParams({ limit: String(LIMIT) });
    if (state.jobs.filter !== 'all') q.set('status', state.jobs.filter);
    try {
      const list = await getJson(`/jobs?${q}`, { signal: controller.signal });
      if (stopped) return;
      updateRows(body, list.jobs);
      state.jobs.count = list.jobs.length;
      state.jobs.updated = new Date().toISOString();
      state.jobs.error = null;
      table.classList.remove('stale');
      const text = `${list.numberMatched ?? list.jobs.length} job(s)` +
        (list.numberMatched > list.jobs.length ? `, showing the newest ${list.jobs.length}` : '');
      if (info.textContent !== text) info.textContent = text; // no repeated announcements
    } catch (err) {
      if (err.name === 'AbortError' || stopped) return;
      state.jobs.error = err.message;
      // Never let old rows pass for current ones.
      const asOf = state.jobs.updated ? `the statuses below are as of ${fmtClock(new Date(state.jobs.updated))}` : 'nothing loaded yet';
      info.textContent = `Could not refresh the jobs: ${err.message}; ${asOf} (retrying)`;
      table.classList.add('stale');
    }
    if (!stopped) timer = setTimeout(refresh, POLL_MS);
  }

  filter.addEventListener('change', () => {
    state.jobs.filter = filter.value;
    refresh();
  });
  refresh();

  return () => {
    stopped = true;
    clearTimeout(timer);
    controller?.abort();
  };
}

/**
 * Bring the table in line with `jobs`, keeping the rows (and their links) of
 * jobs already shown: a poll must not take the keyboard focus away.
 */
function updateRows(body, jobs) {
  const existing = new Map([...body.querySelectorAll('tr[data-job]')].map((tr) => [tr.dataset.job, tr]));
  const rows = jobs.map((job) => {
    const tr = existing.get(job.jobID) || createRow(job);
    updateRow(tr, job);
    return tr;
  });
  // Reorder / insert / remove without touching rows already in place.
  rows.forEach((tr, i) => {
    if (body.children[i] !== tr) body.insertBefore(tr, body.children[i] || null);
  });
  while (body.children.length > rows.length) body.lastElementChild.remove();
  if (!rows.length) body.append(h('tr', {}, h('td', { colspan: 6 }, 'No jobs.')));
}

function createRow(job) {
  const href = `#/jobs/${encodeURIComponent(job.jobID)}`;
  return h('tr', { 'data-job': job.jobID },
    h('td', {}, h('a', { href, class: 'case-link' }, job.case || '(unnamed)')),
    h('td', {}, h('span', { class: 'status-badge' }), h('div', { class: 'muted status-message', style: 'font-size:.85rem' })),
    h('td', {}, h('progress', { max: 100, value: 0, 'aria-label': `progress of ${job.case}` }), h('span', { class: 'progress-text' })),
    h('td', { class: 'eta' }),
    h('td', { class: 'hide-narrow' }, fmtDate(job.created)),
    h('td', { class: 'hide-narrow mono' }, h('a', { href, 'aria-label': `job ${job.jobID}` }, job.jobID.slice(0, 8))));
}

function updateRow(tr, job) {
  const set = (sel, text) => {
    const node = tr.querySelector(sel);
    if (node.textContent !== text) node.textContent = text;
  };
  const badge = tr.querySelector('.status-badge');
  badge.className = `status-badge status-${job.status}`;
  set('.status-badge', job.status);
  set('.status-message', job.message || '');
  const progress = typeof job.progress === 'number' ? job.progress : 0;
  tr.querySelector('progress').value = progress;
  set('.progress-text', ` ${progress} %`);
  set('.eta', job.status === 'running' ? fmtDuration(job.metrics?.eta_seconds) : '—');
}
