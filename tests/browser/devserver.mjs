// Development server for the Tait web front end.
//
//   node devserver.mjs [--port 18081] [--target 127.0.0.1:18080]
//
// It does what the Rust server will do for the page, and proxies the rest:
//   GET /  (Accept: text/html)   -> web/index.html
//   GET /app/case.schema.json    -> api/case.schema.json
//   GET /app/<file>              -> web/<file>   (flat folder, no subfolders)
//   anything else (HTTP and WebSocket upgrades) -> the Tait server at --target
//
// --emulate adds what the prebuilt server lacks (see emulate.mjs): a `kind`
// array in binary snapshots, a `score` message before a cavity's `end`, and
// GET /jobs/{id}/snapshots[/{i}] from the frames it forwarded.
//
// No dependencies beyond Node's standard library.

import http from 'node:http';
import net from 'node:net';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveEmulated, streamRewriter, upgradeHeaders } from './emulate.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, '..', '..');
const webDir = path.join(repo, 'web');
const schemaFile = path.join(repo, 'api', 'case.schema.json');

function arg(name, fallback) {
  const i = process.argv.indexOf(name);
  return i > 0 && process.argv[i + 1] ? process.argv[i + 1] : fallback;
}
const port = Number(arg('--port', process.env.PORT || '18081'));
const [targetHost, targetPortText] = arg('--target', process.env.TAIT_TARGET || '127.0.0.1:18080').split(':');
const targetPort = Number(targetPortText);
const emulate = process.argv.includes('--emulate');

const TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.css': 'text/css; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.json': 'application/json',
  '.svg': 'image/svg+xml',
  '.png': 'image/png',
};

function sendFile(res, file) {
  fs.readFile(file, (err, body) => {
    if (err) {
      res.writeHead(404, { 'content-type': 'text/plain' });
      res.end('not found\n');
      return;
    }
    res.writeHead(200, {
      'content-type': TYPES[path.extname(file)] || 'application/octet-stream',
      'cache-control': 'no-store',
    });
    res.end(body);
  });
}

/** The static part of the routes; returns true when it answered. */
function serveStatic(req, res) {
  if (req.method !== 'GET' && req.method !== 'HEAD') return false;
  const url = new URL(req.url, 'http://x');
  if (url.pathname === '/' && (req.headers.accept || '').includes('text/html')) {
    sendFile(res, path.join(webDir, 'index.html'));
    return true;
  }
  if (url.pathname.startsWith('/app/')) {
    const name = decodeURIComponent(url.pathname.slice('/app/'.length));
    // Flat folder only: refuse anything that could leave it.
    if (!/^[A-Za-z0-9_.-]+$/.test(name) || name.startsWith('.')) {
      res.writeHead(404, { 'content-type': 'text/plain' });
      res.end('not found\n');
      return true;
    }
    sendFile(res, name === 'case.schema.json' ? schemaFile : path.join(webDir, name));
    return true;
  }
  return false;
}

/** Plain HTTP reverse proxy to the Tait server. */
function proxy(req, res) {
  const upstream = http.request(
    { host: targetHost, port: targetPort, method: req.method, path: req.url, headers: req.headers },
    (up) => {
      res.writeHead(up.statusCode, up.statusMessage, up.headers);
      up.pipe(res);
    },
  );
  upstream.on('error', (err) => {
    if (!res.headersSent) {
      res.writeHead(502, { 'content-type': 'application/problem+json' });
      res.end(JSON.stringify({ type: 'urn:tait:dev:bad-gateway', title: 'Tait server unreachable', status: 502, detail: String(err.message) }));
    } else {
      res.destroy();
    }
  });
  req.pipe(upstream);
}

const server = http.createServer((req, res) => {
  if (serveStatic(req, res)) return;
  if (emulate && serveEmulated(req, res)) return;
  proxy(req, res);
});

// WebSocket (and any other upgrade): replay the request head to the target and
// splice the two sockets together.
server.on('upgrade', (req, socket, head) => {
  const upstream = net.connect(targetPort, targetHost, () => {
    let headText = `${req.method} ${req.url} HTTP/${req.httpVersion}\r\n`;
    const headers = emulate ? upgradeHeaders(req.rawHeaders) : req.rawHeaders;
    for (let i = 0; i < headers.length; i += 2) {
      headText += `${headers[i]}: ${headers[i + 1]}\r\n`;
    }
    upstream.write(headText + '\r\n');
    if (head && head.length) upstream.write(head);
    if (emulate) {
      const push = streamRewriter(req, socket, { host: targetHost, port: targetPort });
      upstream.on('data', push);
      upstream.on('end', () => push.end()); // after the rewritten frames still queued
    } else {
      upstream.pipe(socket);
    }
    socket.pipe(upstream);
  });
  const close = () => { socket.destroy(); upstream.destroy(); };
  upstream.on('error', close);
  socket.on('error', close);
  upstream.on('close', () => { if (!emulate) socket.destroy(); });
  socket.on('close', () => upstream.destroy());
});

server.listen(port, '127.0.0.1', () => {
  console.log(`tait dev server: http://127.0.0.1:${port}/  (web/ at /app/, proxying to ${targetHost}:${targetPort}${emulate ? ', emulating kind/score/snapshots' : ''})`);
});
