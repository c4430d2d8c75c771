// The live stream of one job (GET /jobs/{id}/stream, WebSocket), with
// resumption: the highest `seq` seen is remembered and a reconnect asks for
// `?since=<seq>`, so the server replays exactly what was missed (or sends
// `reset` and the current state when it cannot).
//
// The stream is over only after an `end` that is final (not `requeued`, not
// `shutdown`) followed by a close with code 1000. Any other close or error
// reconnects with exponential backoff (0.5 s … 10 s).

import { wsUrl } from './api.js';
import { decodeBinarySnapshot } from './snapshot.js';

export class JobStream {
  /**
   * @param {string} jobId
   * @param {object} handlers
   *   onMessage(msg)          every decoded text message ({type, job, seq, data})
   *   onSnapshot(snapshot)    every decoded binary snapshot
   *   onState({connected, reconnecting, attempt, delay, closedCode, ended})
   */
  constructor(jobId, handlers, { maxPoints = 100000, format = 'binary' } = {}) {
    this.jobId = jobId;
    this.handlers = handlers;
    this.maxPoints = maxPoints;
    this.format = format;
    this.lastSeq = null;
    this.ws = null;
    this.attempt = 0;
    this.reconnects = 0; // successful reconnections (opens after the first)
    this.opened = 0;
    this.finalEnd = false; // a final `end` arrived on this connection
    this.ended = false; // the stream is over for good
    this.stopped = false; // closed by the page (navigation)
    this.timer = 0;
    this.connect();
  }

  url() {
    const q = new URLSearchParams({ format: this.format, max_points: String(this.maxPoints) });
    if (this.lastSeq !== null) q.set('since', String(this.lastSeq));
    return wsUrl(`/jobs/${encodeURIComponent(this.jobId)}/stream?${q}`);
  }

  connect() {
    if (this.stopped || this.ended) return;
    let ws;
    try {
      ws = new WebSocket(this.url());
    } catch (err) {
      this.scheduleReconnect(0);
      return;
    }
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    this.finalEnd = false;
    ws.onopen = () => {
      if (this.opened > 0) this.reconnects++;
      this.opened++;
      this.attempt = 0;
      this.emitState({ connected: true, reconnecting: false });
    };
    ws.onmessage = (ev) => this.receive(ev.data);
    ws.onerror = () => {
      /* a close event follows; the reconnect happens there */
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (this.stopped) return;
      if (this.finalEnd && ev.code === 1000) {
        this.ended = true;
        this.emitState({ connected: false, reconnecting: false, ended: true, closedCode: ev.code });
        return;
      }
      this.scheduleReconnect(ev.code);
    };
  }

  scheduleReconnect(code) {
    const delay = Math.min(10000, 500 * 2 ** this.attempt);
    this.attempt++;
    this.emitState({ connected: false, reconnecting: true, attempt: this.attempt, delay, closedCode: code });
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.connect(), delay);
  }

  /** Reconnect now (the "retry now" button), keeping `since`. */
  retryNow() {
    if (this.ended || this.stopped) return;
    clearTimeout(this.timer);
    if (this.ws) this.ws.close();
    else this.connect();
  }

  receive(data) {
    let msg;
    if (typeof data === 'string') {
      try {
        msg = JSON.parse(data);
      } catch {
        console.warn('stream: a text frame that is not JSON', data.slice(0, 200));
        return;
      }
    } else {
      try {
        msg = decodeBinarySnapshot(data);
      } catch (err) {
        console.warn('stream: bad binary frame', err);
        return;
      }
    }
    if (typeof msg.seq === 'number' && (this.lastSeq === null || msg.seq > this.lastSeq)) this.lastSeq = msg.seq;
    if (typeof data !== 'string') {
      this.handlers.onSnapshot?.(msg);
      return;
    }
    if (msg.type === 'end') {
      const d = msg.data || {};
      this.finalEnd = !d.requeued && !d.shutdown;
    }
    this.handlers.onMessage?.(msg);
  }

  emitState(state) {
    this.handlers.onState?.({ ...state, reconnects: this.reconnects, lastSeq: this.lastSeq });
  }

  /** Close for good (the page navigated away). */
  close() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) this.ws.close(1000, 'page closed');
    this.ws = null;
  }
}
