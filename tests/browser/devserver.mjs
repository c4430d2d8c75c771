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
// No dependencies beyond Node's standard library.

import http from 'node:http';
import net from 'node:net';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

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
  if (!serveStatic(req, res)) proxy(req, res);
});

// WebSocket (and any other upgrade): replay the request head to the target and
// splice the two sockets together.
server.on('upgrade', (req, socket, head) => {
  const upstream = net.connect(targetPort, targetHost, () => {
    let headText = `${req.method} ${req.url} HTTP/${req.httpVersion}\r\n`;
    for (let i = 0; i < req.rawHeaders.length; i += 2) {
      headText += `${req.rawHeaders[i]}: ${req.rawHeaders[i + 1]}\r\n`;
    }
    upstream.write(headText + '\r\n');
    if (head && head.length) upstream.write(head);
    upstream.pipe(socket);
    socket.pipe(upstream);
  });
  const close = () => { socket.destroy(); upstream.destroy(); };
  upstream.on('error', close);
  socket.on('error', close);
  upstream.on('close', () => socket.destroy());
  socket.on('close', () => upstream.destroy());
});

server.listen(port, '127.0.0.1', () => {
  console.log(`tait dev server: http://127.0.0.1:${port}/  (web/ at /app/, proxying to ${targetHost}:${targetPort})`);
});
