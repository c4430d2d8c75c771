// Tait web front end: hash router, shared state, API-token prompt.
//
// Routes (shareable URLs):
//   #/            job list
//   #/submit      submit a case
//   #/jobs/<id>   one job, live
//
// window.taitState exposes the page state for tests and debugging.

import { onUnauthorized, getToken, setToken } from './api.js';
import { renderJobList } from './joblist.js';
import { renderSubmit } from './submit.js';
import { renderJobPage } from './jobpage.js';

export const state = {
  route: { page: 'jobs', id: null, hash: '#/' },
  tokenRequired: false,
  jobs: { count: 0, filter: 'all', updated: null, error: null },
  submit: { caseName: null, clientErrors: [], serverErrors: [], estimate: null, submitted: null },
  job: null,
};
window.taitState = state;

let cleanup = null; // the current page's teardown (timers, sockets)

function parseRoute(hash) {
  const path = (hash || '#/').replace(/^#/, '') || '/';
  let m;
  if (path === '/' || path === '') return { page: 'jobs', id: null };
  if (path === '/submit') return { page: 'submit', id: null };
  if ((m = /^\/jobs\/([^/?#]+)$/.exec(path))) return { page: 'job', id: decodeURIComponent(m[1]) };
  return { page: 'notfound', id: null };
}

function route() {
  if (cleanup) {
    try {
      cleanup();
    } catch (err) {
      console.warn(err);
    }
    cleanup = null;
  }
  const r = parseRoute(location.hash);
  state.route = { ...r, hash: location.hash || '#/' };
  state.job = null;
  for (const [id, page] of [['nav-jobs', 'jobs'], ['nav-submit', 'submit']]) {
    const link = document.getElementById(id);
    if (page === r.page) link.setAttribute('aria-current', 'page');
    else link.removeAttribute('aria-current');
  }
  const main = document.getElementById('main');
  main.replaceChildren();
  if (r.page === 'jobs') cleanup = renderJobList(main, state);
  else if (r.page === 'submit') cleanup = renderSubmit(main, state);
  else if (r.page === 'job') cleanup = renderJobPage(main, state, r.id);
  else {
    document.title = 'Not found — Tait';
    const h1 = document.createElement('h1');
    h1.textContent = 'No such page';
    const p = document.createElement('p');
    p.innerHTML = 'Go to the <a href="#/">job list</a>.';
    main.append(h1, p);
  }
}

/** Move focus to the new page's heading after a navigation (screen readers, keyboard). */
function focusMain() {
  const heading = document.querySelector('main h1');
  if (heading) {
    heading.tabIndex = -1;
    heading.focus({ preventScroll: true });
  }
}

function setUpTokenPanel() {
  const panel = document.getElementById('token-panel');
  const form = document.getElementById('token-form');
  const input = document.getElementById('token-input');
  onUnauthorized(() => {
    state.tokenRequired = true;
    if (panel.hidden) {
      panel.hidden = false;
      input.value = getToken();
      input.focus();
    }
  });
  form.addEventListener('submit', (e) => {
    e.preventDefault();
    setToken(input.value.trim());
    panel.hidden = true;
    state.tokenRequired = false;
    route(); // reload the page's data with the token
  });
  document.getElementById('token-clear').addEventListener('click', () => {
    setToken('');
    input.value = '';
  });
}

window.addEventListener('hashchange', () => {
  route();
  focusMain();
});
setUpTokenPanel();
route();
