// Submit page (#/submit): pick a shipped case, edit its JSON, check it (client
// side against /app/case.schema.json, and POST /cases/check for the server's
// verdict and cost estimate), then POST /jobs and go to the job page.

import { getJson, sendJson, ApiError } from './api.js';
import { validate } from './schema.js';
import { h, fmtNumber, fmtDuration, fmtBytes } from './util.js';

let schemaPromise = null;
function loadSchema() {
  if (!schemaPromise) {
    schemaPromise = fetch('/app/case.schema.json', { cache: 'no-store' }).then((r) => {
      if (!r.ok) throw new Error(`GET /app/case.schema.json: HTTP ${r.status}`);
      return r.json();
    });
    schemaPromise.catch(() => { schemaPromise = null; });
  }
  return schemaPromise;
}

export function renderSubmit(main, state) {
  document.title = 'Submit a case — Tait';
  const select = h('select', { id: 'case-select', name: 'case' }, h('option', { value: '' }, 'Loading cases…'));
  const description = h('p', { id: 'case-description', class: 'muted' });
  const editor = h('textarea', {
    id: 'case-editor', name: 'case-json', spellcheck: 'false', autocomplete: 'off',
    'aria-describedby': 'editor-help',
  });
  const checkButton = h('button', { id: 'check-button', type: 'button' }, 'Check');
  const submitButton = h('button', { id: 'submit-button', type: 'button' }, 'Submit');
  const result = h('div', { id: 'check-result', 'aria-live': 'polite' });
  const errorList = h('ul', { id: 'case-errors', class: 'error-list' });

  main.append(
    h('h1', {}, 'Submit a case'),
    h('div', { class: 'submit-grid' },
      h('section', { class: 'panel', 'aria-labelledby': 'editor-heading' },
        h('h2', { id: 'editor-heading' }, 'Case'),
        h('div', { class: 'controls' },
          h('div', { class: 'group' }, h('label', { for: 'case-select' }, 'Shipped case'), select)),
        description,
        h('label', { for: 'case-editor' }, 'Case JSON'),
        h('p', { id: 'editor-help', class: 'muted' }, 'Edit the case, then Check (schema and server) or Submit.'),
        editor,
        h('div', { class: 'controls', style: 'margin-top:.6rem' }, checkButton, submitButton)),
      h('section', { class: 'panel', 'aria-labelledby': 'check-heading' },
        h('h2', { id: 'check-heading' }, 'Check'),
        errorList,
        result)));

  let alive = true;

  async function loadCase(name) {
    if (!name) return;
    try {
      const c = await getJson(`/cases/${encodeURIComponent(name)}`);
      if (!alive) return;
      editor.value = JSON.stringify(c, null, 2);
      description.textContent = c.description || '';
      state.submit.caseName = name;
      clearResults();
    } catch (err) {
      showErrors([{ path: '', message: `Could not load case ${name}: ${err.message}` }], 'server');
    }
  }

  getJson('/cases').then((list) => {
    if (!alive) return;
    const cases = list.cases || [];
    select.replaceChildren(...cases.map((c) => h('option', { value: c.name }, c.name)));
    const preferred = state.submit.caseName && cases.some((c) => c.name === state.submit.caseName)
      ? state.submit.caseName : cases[0]?.name;
    select.value = preferred || '';
    state.submit.cases = cases.map((c) => c.name);
    loadCase(select.value);
  }).catch((err) => {
    select.replaceChildren(h('option', { value: '' }, 'could not load cases'));
    showErrors([{ path: '', message: err.message }], 'server');
  });
  select.addEventListener('change', () => loadCase(select.value));
  loadSchema().catch(() => {}); // warm up

  function clearResults() {
    errorList.replaceChildren();
    result.replaceChildren();
    state.submit.clientErrors = [];
    state.submit.serverErrors = [];
    state.submit.estimate = null;
  }

  /**
   * Select `path`'s last key in the editor: each key of the path is looked for
   * after the previous one, which finds the right "temperature" in
   * physics.heat.edges.top.temperature (a heuristic, not a JSON parser).
   */
  function focusPath(path) {
    const keys = path.split('.').map((k) => k.replace(/\[\d+\]/g, '')).filter(Boolean);
    if (!keys.length) return;
    let at = -1;
    let from = 0;
    for (const key of keys) {
      const found = editor.value.indexOf(`"${key}"`, from);
      if (found < 0) break;
      at = found;
      from = found + key.length + 2;
    }
    editor.focus();
    if (at >= 0) {
      const key = editor.value.slice(at + 1, editor.value.indexOf('"', at + 1));
      editor.setSelectionRange(at, at + key.length + 2);
      const line = editor.value.slice(0, at).split('\n').length;
      const lineHeight = parseFloat(getComputedStyle(editor).lineHeight) || 18;
      editor.scrollTop = Math.max(0, (line - 4) * lineHeight);
    }
  }

  function showErrors(errors, source) {
    for (const e of errors) {
      errorList.append(h('li', { 'data-path': e.path || '', 'data-source': source },
        e.path ? h('button', { type: 'button', class: 'path mono', onclick: () => focusPath(e.path), title: 'show in the editor' }, e.path) : null,
        e.path ? ': ' : '',
        e.message,
        h('span', { class: 'muted' }, ` (${source === 'client' ? 'schema' : 'server'})`)));
    }
  }

  /** Parse the editor; returns the case or null (and shows the syntax error). */
  function parseEditor() {
    try {
      return JSON.parse(editor.value);
    } catch (err) {
      showErrors([{ path: '', message: `not valid JSON: ${err.message}` }], 'client');
      state.submit.clientErrors = [{ path: '', message: err.message }];
      return null;
    }
  }

  async function check() {
    clearResults();
    const value = parseEditor();
    if (!value) return false;
    checkButton.disabled = true;
    try {
      // 1. the schema, in the browser
      try {
        const schema = await loadSchema();
        const errs = validate(schema, value);
        state.submit.clientErrors = errs;
        showErrors(errs, 'client');
      } catch (err) {
        result.append(h('p', { class: 'muted' }, `Schema check unavailable: ${err.message}`));
      }
      // 2. the server: validity, particle count, cost
      try {
        const est = await sendJson('POST', '/cases/check', value);
        state.submit.estimate = est;
        result.append(estimateView(est));
        return state.submit.clientErrors.length === 0;
      } catch (err) {
        const errs = err instanceof ApiError ? err.errors : [{ path: '', message: err.message }];
        state.submit.serverErrors = errs;
        showErrors(errs, 'server');
        return false;
      }
    } finally {
      checkButton.disabled = false;
      if (alive) state.submit.checked = (state.submit.checked || 0) + 1;
    }
  }

  async function submit() {
    clearResults();
    const value = parseEditor();
    if (!value) return;
    submitButton.disabled = true;
    try {
      const job = await sendJson('POST', '/jobs', value);
      state.submit.submitted = job.jobID;
      location.hash = `#/jobs/${encodeURIComponent(job.jobID)}`;
    } catch (err) {
      const errs = err instanceof ApiError ? err.errors : [{ path: '', message: err.message }];
      state.submit.serverErrors = errs;
      showErrors(errs, 'server');
      submitButton.disabled = false;
    }
  }

  checkButton.addEventListener('click', check);
  submitButton.addEventListener('click', submit);
  return () => { alive = false; };
}

function estimateView(est) {
  const p = est.particles || {};
  return h('div', { class: 'ok-box', id: 'estimate' },
    h('p', {}, h('strong', {}, 'The server accepts this case.')),
    h('dl', { class: 'facts' },
      h('dt', {}, 'Method'), h('dd', {}, est.method || '—'),
      h('dt', {}, 'Particles'), h('dd', { id: 'estimate-particles' }, `${est.particles_total ?? '—'} (${p.fluid ?? '?'} fluid, ${p.boundary ?? '?'} boundary)`),
      h('dt', {}, 'Δt'), h('dd', {}, `${fmtNumber(est.dt)} s (${est.dt_limit || '—'})`),
      h('dt', {}, 'Steps'), h('dd', {}, String(est.estimated_steps ?? '—')),
      h('dt', {}, 'Estimated time'), h('dd', { id: 'estimate-seconds' }, fmtDuration(est.estimated_seconds)),
      h('dt', {}, 'Output'), h('dd', {}, fmtBytes(est.estimated_output_bytes)),
      h('dt', {}, 'Memory'), h('dd', {}, fmtBytes(est.estimated_memory_bytes)),
      h('dt', {}, 'Within limits'), h('dd', {}, est.limits ? (est.limits.within ? 'yes' : 'no') : '—')));
}
