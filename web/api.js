// REST helpers for the Tait API (same origin, relative paths).
//
// Every request carries `Authorization: Bearer <token>` when a token is stored
// (localStorage `tait-token`). A 401 answer calls the handler registered with
// onUnauthorized() so the page can ask for a token.

const TOKEN_KEY = 'tait-token';
let unauthorizedHandler = () => {};

export function getToken() {
  try {
    return localStorage.getItem(TOKEN_KEY) || '';
  } catch {
    return '';
  }
}

export function setToken(token) {
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token);
    else localStorage.removeItem(TOKEN_KEY);
  } catch {
    /* storage disabled: the token lives only as long as this call chain */
  }
}

export function onUnauthorized(handler) {
  unauthorizedHandler = handler;
}

/** An HTTP failure with the RFC 9457 problem document, when the server sent one. */
export class ApiError extends Error {
  constructor(status, problem, fallbackText) {
    const title = problem?.title || fallbackText || `HTTP ${status}`;
    super(problem?.detail ? `${title}: ${problem.detail}` : title);
    this.status = status;
    this.problem = problem || null;
  }
  /** `[{path, message}]` from the problem, or one entry with the message. */
  get errors() {
    const list = this.problem?.errors;
    if (Array.isArray(list) && list.length) return list;
    return [{ path: '', message: this.message }];
  }
}

function authHeaders(extra = {}) {
  const headers = { ...extra };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  return headers;
}

/**
 * fetch() with the token; returns the Response when it is 2xx, throws ApiError otherwise.
 * @param {string} path  relative to the origin, e.g. "/jobs?limit=50"
 */
export async function request(path, { method = 'GET', body, headers = {}, signal } = {}) {
  const init = { method, headers: authHeaders(headers), signal, cache: 'no-store' };
  if (body !== undefined) {
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
    init.headers['Content-Type'] = 'application/json';
  }
  const res = await fetch(path, init);
  if (res.ok) return res;
  let problem = null;
  const text = await res.text().catch(() => '');
  try {
    problem = JSON.parse(text);
  } catch {
    /* not JSON: keep the text as the message */
  }
  if (res.status === 401) unauthorizedHandler();
  throw new ApiError(res.status, problem, text.slice(0, 200) || res.statusText);
}

export async function getJson(path, options) {
  const res = await request(path, options);
  return res.json();
}

export async function sendJson(method, path, body, options = {}) {
  const res = await request(path, { ...options, method, body });
  const text = await res.text();
  return text ? JSON.parse(text) : null;
}

/** An href usable where no header can be set (download links, WebSocket). */
export function withAccessToken(href) {
  const token = getToken();
  if (!token) return href;
  const sep = href.includes('?') ? '&' : '?';
  return `${href}${sep}access_token=${encodeURIComponent(token)}`;
}

/** ws:// or wss:// URL of a path on this origin, with the token as a query parameter. */
export function wsUrl(path) {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return withAccessToken(`${proto}//${location.host}${path}`);
}
