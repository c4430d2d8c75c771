// Emulation of server features the prebuilt server lacks, for the dev server
// (`node devserver.mjs --emulate`). Development only: it lets live_view.mjs run
// its score / kind / replay checks end to end before the Rust side has them.
//
//   * `kind` array: appended to every binary snapshot frame the proxy forwards,
//     1 for particles outside the shipped case's domain (walls, ghosts), else 0.
//   * `score` message: sent just before a final `end`, built from the job's
//     profiles.csv (profile,coord,sph,reference) and the summary's errors.
//   * GET /jobs/{id}/snapshots and /jobs/{id}/snapshots/{i}: the snapshot frames
//     the proxy has forwarded for that job (with `kind`), one per step.
//
// The WebSocket is parsed frame by frame in the server → client direction
// (compression is switched off by dropping Sec-WebSocket-Extensions from the
// upgrade request); fragmented messages pass through untouched.

import http from 'node:http';

const framesByJob = new Map(); // job id → Map(step → {step, time, frame})
const MAX_FRAMES = 64;

/** GET on the target server, JSON or text, with the client's Authorization header. */
function upstreamGet(target, path, auth, asText = false) {
  return new Promise((resolve) => {
    const req = http.get({ host: target.host, port: target.port, path, headers: auth ? { authorization: auth } : {} }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => {
        if (res.statusCode !== 200) return resolve(null);
        const text = Buffer.concat(chunks).toString('utf8');
        try {
          resolve(asText ? text : JSON.parse(text));
        } catch {
          resolve(null);
        }
      });
    });
    req.on('error', () => resolve(null));
  });
}

function encodeFrame(opcode, payload) {
  const n = payload.length;
  let head;
  if (n < 126) head = Buffer.from([0x80 | opcode, n]);
  else if (n < 65536) {
    head = Buffer.alloc(4);
    head[0] = 0x80 | opcode;
    head[1] = 126;
    head.writeUInt16BE(n, 2);
  } else {
    head = Buffer.alloc(10);
    head[0] = 0x80 | opcode;
    head[1] = 127;
    head.writeBigUInt64BE(BigInt(n), 2);
  }
  return Buffer.concat([head, payload]);
}

/** Add a `kind` array to a binary snapshot payload; returns {payload, step, time}. */
function addKind(payload, domain) {
  const h = payload.readUInt32LE(0);
  const message = JSON.parse(payload.subarray(4, 4 + h).toString('utf8'));
  const data = message.data;
  if (!domain || data.arrays.some((a) => a.name === 'kind')) return { payload, step: data.step, time: data.time };
  const count = data.count;
  const ix = data.arrays.findIndex((a) => a.name === 'x');
  const iy = data.arrays.findIndex((a) => a.name === 'y');
  const start = 4 + h;
  const kind = Buffer.alloc(4 * count);
  const eps = 1e-6 * Math.max(domain.max[0] - domain.min[0], domain.max[1] - domain.min[1]);
  for (let i = 0; i < count; i++) {
    const x = payload.readFloatLE(start + 4 * (ix * count + i));
    const y = payload.readFloatLE(start + 4 * (iy * count + i));
    const outside = x < domain.min[0] - eps || x > domain.max[0] + eps || y < domain.min[1] - eps || y > domain.max[1] + eps;
    kind.writeFloatLE(outside ? 1 : 0, 4 * i);
  }
  data.arrays.push({ name: 'kind', unit: '' });
  let header = JSON.stringify(message);
  while ((4 + Buffer.byteLength(header)) % 4) header += ' ';
  const hb = Buffer.from(header, 'utf8');
  const len = Buffer.alloc(4);
  len.writeUInt32LE(hb.length, 0);
  return { payload: Buffer.concat([len, hb, payload.subarray(start), kind]), step: data.step, time: data.time };
}

const PROFILE_NAMES = {
  u_vs_y: { name: 'u along the vertical centreline x = 0.5', axis: 'y', quantity: 'u' },
  v_vs_x: { name: 'v along the horizontal centreline y = 0.5', axis: 'x', quantity: 'v' },
};

/** The score message of the contract, from profiles.csv and the end's summary. */
function scoreMessage(end, csv) {
  const groups = new Map();
  for (const line of csv.trim().split('\n').slice(1)) {
    const [profile, coord, sph, reference] = line.split(',');
    if (!groups.has(profile)) groups.set(profile, { sampled: [], reference: [] });
    groups.get(profile).sampled.push([Number(coord), Number(sph)]);
    groups.get(profile).reference.push([Number(coord), Number(reference)]);
  }
  const profiles = [...groups].map(([key, g]) => {
    const meta = PROFILE_NAMES[key] || { name: key, axis: 'x', quantity: key };
    g.sampled.sort((a, b) => a[0] - b[0]);
    return { ...meta, axis_unit: 'm', unit: 'm/s', sampled: g.sampled, reference: g.reference, reference_label: 'Ghia et al. 1982' };
  });
  const s = end.data.summary;
  return { type: 'score', job: end.job, seq: end.seq, data: { step: s.steps, time: s.simulated_time, errors: s.errors, profiles } };
}

/** Answer the emulated snapshot routes; returns true when it did. */
export function serveEmulated(req, res) {
  const url = new URL(req.url, 'http://x');
  let m = /^\/jobs\/([^/]+)\/snapshots$/.exec(url.pathname);
  if (req.method === 'GET' && m && framesByJob.get(m[1])?.size) {
    const list = [...framesByJob.get(m[1]).values()].sort((a, b) => a.step - b.step);
    res.writeHead(200, { 'content-type': 'application/json' });
    res.end(JSON.stringify({ snapshots: list.map((f, i) => ({ index: i, step: f.step, time: f.time, href: `/jobs/${m[1]}/snapshots/${i}` })) }));
    return true;
  }
  m = /^\/jobs\/([^/]+)\/snapshots\/(\d+)$/.exec(url.pathname);
  if (req.method === 'GET' && m && framesByJob.get(m[1])?.size) {
    const list = [...framesByJob.get(m[1]).values()].sort((a, b) => a.step - b.step);
    const f = list[Number(m[2])];
    if (!f) return false;
    res.writeHead(200, { 'content-type': 'application/octet-stream' });
    res.end(f.frame);
    return true;
  }
  return false;
}

/** Remove the headers that would let the two ends agree on compression. */
export function upgradeHeaders(rawHeaders) {
  const out = [];
  for (let i = 0; i < rawHeaders.length; i += 2) {
    if (rawHeaders[i].toLowerCase() !== 'sec-websocket-extensions') out.push(rawHeaders[i], rawHeaders[i + 1]);
  }
  return out;
}

/**
 * A transform for the server → client bytes of one stream: call `push(chunk)`
 * with what the server sent; it writes the (rewritten) bytes to `out`.
 */
export function streamRewriter(req, out, target) {
  const jobId = (/^\/jobs\/([^/]+)\/stream/.exec(new URL(req.url, 'http://x').pathname) || [])[1];
  const auth = req.headers.authorization || (() => {
    const t = new URL(req.url, 'http://x').searchParams.get('access_token');
    return t ? `Bearer ${t}` : '';
  })();
  let buf = Buffer.alloc(0);
  let headDone = false;
  let fragmented = false;
  // Everything is written in order through this chain (some frames need an async look-up).
  let chain = Promise.resolve();
  const domainPromise = jobId
    ? upstreamGet(target, `/jobs/${jobId}`, auth).then((info) => (info?.case ? upstreamGet(target, `/cases/${info.case}`, auth) : null)).then((c) => c?.domain || null)
    : Promise.resolve(null);
  const write = (b) => { chain = chain.then(() => { if (!out.destroyed) out.write(b); }); };

  function frames() {
    for (;;) {
      if (buf.length < 2) return;
      const b0 = buf[0], b1 = buf[1];
      let len = b1 & 0x7f;
      let off = 2;
      if (len === 126) { if (buf.length < 4) return; len = buf.readUInt16BE(2); off = 4; }
      else if (len === 127) { if (buf.length < 10) return; len = Number(buf.readBigUInt64BE(2)); off = 10; }
      if (b1 & 0x80) off += 4; // a server never masks; tolerate it anyway (passed through raw)
      if (buf.length < off + len) return;
      const raw = buf.subarray(0, off + len);
      const payload = buf.subarray(off, off + len);
      buf = buf.subarray(off + len);
      const fin = (b0 & 0x80) !== 0;
      const opcode = b0 & 0x0f;
      if (fragmented || !fin || (b1 & 0x80) || (opcode !== 1 && opcode !== 2)) {
        if (opcode === 0 && fin) fragmented = false;
        else if (!fin && opcode !== 0) fragmented = true;
        write(Buffer.from(raw));
        continue;
      }
      const copy = Buffer.from(payload);
      if (opcode === 2) {
        chain = chain.then(async () => {
          const domain = await domainPromise;
          let result;
          try { result = addKind(copy, domain); } catch { result = { payload: copy }; }
          if (jobId && result.step !== undefined) {
            if (!framesByJob.has(jobId)) framesByJob.set(jobId, new Map());
            const m = framesByJob.get(jobId);
            m.set(result.step, { step: result.step, time: result.time, frame: result.payload });
            while (m.size > MAX_FRAMES) m.delete(m.keys().next().value);
          }
          if (!out.destroyed) out.write(encodeFrame(2, result.payload));
        });
      } else {
        chain = chain.then(async () => {
          let msg = null;
          try { msg = JSON.parse(copy.toString('utf8')); } catch { /* pass through */ }
          if (msg?.type === 'end' && msg.data?.summary?.errors && !msg.data.requeued && !msg.data.shutdown) {
            const csv = await upstreamGet(target, `/jobs/${jobId}/results/profiles.csv`, auth, true);
            if (csv && !out.destroyed) out.write(encodeFrame(1, Buffer.from(JSON.stringify(scoreMessage(msg, csv)))));
          }
          if (!out.destroyed) out.write(encodeFrame(1, copy));
        });
      }
    }
  }

  let raw = false; // the upgrade was refused: pass the answer through as it is
  push.end = () => { chain = chain.then(() => out.end()); };
  return push;
  function push(chunk) {
    if (raw) return write(Buffer.from(chunk));
    if (!headDone) {
      buf = Buffer.concat([buf, chunk]);
      const end = buf.indexOf('\r\n\r\n');
      if (end < 0) return;
      const head = buf.subarray(0, end + 4);
      write(Buffer.from(head));
      buf = buf.subarray(end + 4);
      headDone = true;
      if (!/^HTTP\/1\.1 101/.test(head.toString('latin1'))) {
        raw = true;
        if (buf.length) write(Buffer.from(buf));
        buf = Buffer.alloc(0);
        return;
      }
      frames();
      return;
    }
    buf = Buffer.concat([buf, chunk]);
    frames();
  }
}
