// Job list (#/): GET /jobs?limit=…&status=…, newest first, polled every 2 s.

import { getJson } from './api.js';
import { h, fmtDate, fmtDuration } from './util.js';

const STATUSES = ['all', 'accepted', 'running', 'successful', 'failed', 'dismissed'];
const LIMIT = 100;
const POLL_MS = 2000;

export function renderJobList(main, state) {
  document.title = 'Jobs — Tait';
  const filter = h('select', { id: 'status-filter', name: 'status' },
    STATUSES.map((s) => h('option', { value: s, selected: s === state.jobs.filter }, s)));
  const info = h('p', { id: 'jobs-info', class: 'muted', 'aria-live': 'polite' }, 'Loading…');
  const body = h('tbody', { id: 'jobs-body' });
  main.append(
    h('h1', {}, 'Jobs'),
    h('section', { class: 'panel' },
      h('div', { class: 'controls' },
        h('div', { class: 'group' }, h('label', { for: 'status-filter' }, 'Status'), filter),
        h('a', { href: '#/submit', class: 'button', id: 'new-job-link' }, 'Submit a case')),
      info,
      h('div', { class: 'table-wrap' },
        h('table', { id: 'jobs-table' },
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
      body.replaceChildren(...list.jobs.map(row));
      if (!list.jobs.length) body.append(h('tr', {}, h('td', { colspan: 6 }, 'No jobs.')));
      state.jobs.count = list.jobs.length;
      state.jobs.updated = new Date().toISOString();
      state.jobs.error = null;
      info.textContent = `${list.numberMatched ?? list.jobs.length} job(s)` +
        (list.numberMatched > list.jobs.length ? `, showing the newest ${list.jobs.length}` : '');
    } catch (err) {
      if (err.name === 'AbortError' || stopped) return;
      state.jobs.error = err.message;
      info.textContent = `Could not load the jobs: ${err.message} (retrying)`;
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

function row(job) {
  const href = `#/jobs/${encodeURIComponent(job.jobID)}`;
  const progress = typeof job.progress === 'number' ? job.progress : 0;
  const eta = job.status === 'running' ? fmtDuration(job.metrics?.eta_seconds) : '—';
  return h('tr', { 'data-job': job.jobID },
    h('td', {}, h('a', { href }, job.case || '(unnamed)')),
    h('td', {}, h('span', { class: `status-badge status-${job.status}` }, job.status),
      job.message ? h('div', { class: 'muted', style: 'font-size:.85rem' }, job.message) : null),
    h('td', {},
      h('progress', { max: 100, value: progress, 'aria-label': `progress of ${job.case}` }),
      ` ${progress} %`),
    h('td', {}, eta),
    h('td', { class: 'hide-narrow' }, fmtDate(job.created)),
    h('td', { class: 'hide-narrow mono' }, h('a', { href }, job.jobID.slice(0, 8))));
}
