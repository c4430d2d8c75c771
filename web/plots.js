// Line plots on a 2D canvas: the residual history (log y) and the score
// profiles (sampled line + reference markers). Sized to the canvas's CSS box,
// sharp on high-DPI screens.

/** Line colours with ≥ 4.5:1 contrast on white, told apart by dash pattern too. */
export const SERIES_COLOURS = ['#0b5cad', '#b3261e', '#1b7a3a', '#7b3fa0', '#a35200', '#00707a', '#5c5c5c'];
const DASHES = [[], [6, 3], [2, 3], [8, 3, 2, 3], [1, 2], [10, 4], [4, 4]];

function prepare(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const r = canvas.getBoundingClientRect();
  const width = Math.max(r.width, 10), height = Math.max(r.height, 10);
  if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
    canvas.width = Math.round(width * dpr);
    canvas.height = Math.round(height * dpr);
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, width, height);
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, width, height);
  ctx.font = '12px system-ui, sans-serif';
  return { ctx, width, height };
}

/** A short number for an axis tick. */
export function tickLabel(v) {
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(0);
  return String(Number(v.toPrecision(3)));
}

/** About n "nice" ticks between lo and hi (linear axis). */
export function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Number(v.toPrecision(12)));
  return out;
}

function frame(ctx, box) {
  ctx.strokeStyle = '#444';
  ctx.lineWidth = 1;
  ctx.setLineDash([]);
  ctx.strokeRect(box.x + 0.5, box.y + 0.5, box.w, box.h);
}

/**
 * Residual history: x = step (column "step" when present, else the row index),
 * y = each residual column on a log10 scale. Values ≤ 0 or not finite are gaps.
 * @param {HTMLCanvasElement} canvas
 * @param {string[]} columns
 * @param {number[][]} rows
 * @param {string[]} series   the columns to draw
 */
export function drawResidualPlot(canvas, columns, rows, series) {
  const { ctx, width, height } = prepare(canvas);
  const box = { x: 58, y: 10, w: width - 70, h: height - 44 };
  if (box.w < 20 || box.h < 20) return;
  const xi = columns.indexOf('step');
  const idx = series.map((s) => columns.indexOf(s));
  let x0 = Infinity, x1 = -Infinity, l0 = Infinity, l1 = -Infinity;
  rows.forEach((row, r) => {
    const x = xi >= 0 ? row[xi] : r;
    if (x < x0) x0 = x;
    if (x > x1) x1 = x;
    for (const k of idx) {
      const v = row[k];
      if (v > 0 && Number.isFinite(v)) {
        const l = Math.log10(v);
        if (l < l0) l0 = l;
        if (l > l1) l1 = l;
      }
    }
  });
  frame(ctx, box);
  ctx.fillStyle = '#222';
  if (!rows.length || l0 === Infinity) {
    ctx.fillText('no residuals yet', box.x + 10, box.y + 20);
    return;
  }
  if (x1 === x0) x1 = x0 + 1;
  l0 = Math.floor(l0);
  l1 = Math.ceil(l1);
  if (l1 === l0) l1 = l0 + 1;
  const X = (x) => box.x + ((x - x0) / (x1 - x0)) * box.w;
  const Y = (l) => box.y + box.h - ((l - l0) / (l1 - l0)) * box.h;

  // Decade grid and labels, thinned to at most ~8.
  const every = Math.max(1, Math.ceil((l1 - l0) / 8));
  ctx.textAlign = 'right';
  ctx.textBaseline = 'middle';
  for (let l = l0; l <= l1; l += every) {
    ctx.strokeStyle = '#e3e3e3';
    ctx.beginPath();
    ctx.moveTo(box.x, Y(l));
    ctx.lineTo(box.x + box.w, Y(l));
    ctx.stroke();
    ctx.fillStyle = '#222';
    ctx.fillText(`1e${l}`, box.x - 4, Y(l));
  }
  ctx.textAlign = 'center';
  ctx.textBaseline = 'top';
  for (const t of niceTicks(x0, x1, Math.max(2, Math.floor(box.w / 90)))) {
    ctx.fillText(tickLabel(t), X(t), box.y + box.h + 4);
  }
  ctx.fillText(xi >= 0 ? 'step' : 'row', box.x + box.w / 2, box.y + box.h + 18);

  ctx.save();
  ctx.beginPath();
  ctx.rect(box.x, box.y, box.w, box.h);
  ctx.clip();
  ctx.lineWidth = 1.6;
  // A long history is thinned to about two rows per pixel column, keeping the
  // largest value of each group (a residual spike stays visible) and the last row.
  const stride = Math.max(1, Math.floor(rows.length / (2 * box.w)));
  idx.forEach((k, s) => {
    if (k < 0) return;
    const colour = SERIES_COLOURS[s % SERIES_COLOURS.length];
    ctx.strokeStyle = colour;
    ctx.fillStyle = colour;
    ctx.setLineDash(DASHES[s % DASHES.length]);
    ctx.beginPath();
    const lonely = []; // points with no drawn neighbour: shown as dots
    let run = 0;
    let last = null;
    for (let r = 0; r < rows.length; r += stride) {
      let v = -Infinity;
      let at = r;
      for (let q = r; q < Math.min(r + stride, rows.length); q++) {
        const w = rows[q][k];
        if (w > 0 && Number.isFinite(w) && w > v) { v = w; at = q; }
      }
      if (v === -Infinity) {
        if (run === 1) lonely.push(last);
        run = 0;
        continue;
      }
      const px = X(xi >= 0 ? rows[at][xi] : at), py = Y(Math.log10(v));
      if (run) ctx.lineTo(px, py);
      else ctx.moveTo(px, py);
      run++;
      last = [px, py];
    }
    if (run === 1) lonely.push(last);
    ctx.stroke();
    ctx.setLineDash([]);
    for (const [px, py] of lonely) {
      ctx.beginPath();
      ctx.arc(px, py, 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
  });
  ctx.restore();
}

/**
 * One score profile: the sampled values as a line, the reference as markers.
 * A profile along y (a vertical centreline) is drawn with y vertical.
 */
export function drawProfilePlot(canvas, profile) {
  const { ctx, width, height } = prepare(canvas);
  const box = { x: 56, y: 10, w: width - 68, h: height - 48 };
  if (box.w < 20 || box.h < 20) return;
  const vertical = profile.axis === 'y';
  const sampled = (profile.sampled || []).filter((p) => p.every(Number.isFinite));
  const reference = (profile.reference || []).filter((p) => p.every(Number.isFinite));
  const all = sampled.concat(reference);
  frame(ctx, box);
  if (!all.length) return;
  let a0 = Math.min(...all.map((p) => p[0])), a1 = Math.max(...all.map((p) => p[0]));
  let v0 = Math.min(...all.map((p) => p[1])), v1 = Math.max(...all.map((p) => p[1]));
  if (a1 === a0) a1 = a0 + 1;
  if (v1 === v0) v1 = v0 + 1;
  const padV = 0.05 * (v1 - v0);
  v0 -= padV;
  v1 += padV;
  // Horizontal and vertical data ranges of the plot.
  const [h0, h1, k0, k1] = vertical ? [v0, v1, a0, a1] : [a0, a1, v0, v1];
  const X = (h) => box.x + ((h - h0) / (h1 - h0)) * box.w;
  const Y = (k) => box.y + box.h - ((k - k0) / (k1 - k0)) * box.h;
  const point = (p) => (vertical ? [X(p[1]), Y(p[0])] : [X(p[0]), Y(p[1])]);

  ctx.fillStyle = '#222';
  ctx.textAlign = 'center';
  ctx.textBaseline = 'top';
  for (const t of niceTicks(h0, h1, 6)) ctx.fillText(tickLabel(t), X(t), box.y + box.h + 4);
  ctx.textAlign = 'right';
  ctx.textBaseline = 'middle';
  for (const t of niceTicks(k0, k1, 6)) ctx.fillText(tickLabel(t), box.x - 4, Y(t));
  const axisText = `${profile.axis} (${profile.axis_unit || ''})`;
  const quantityText = `${profile.quantity} (${profile.unit || ''})`;
  ctx.textAlign = 'center';
  ctx.textBaseline = 'top';
  ctx.fillText(vertical ? quantityText : axisText, box.x + box.w / 2, box.y + box.h + 20);
  ctx.save();
  ctx.translate(12, box.y + box.h / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textBaseline = 'middle';
  ctx.fillText(vertical ? axisText : quantityText, 0, 0);
  ctx.restore();

  const sorted = sampled.slice().sort((p, q) => p[0] - q[0]);
  ctx.strokeStyle = SERIES_COLOURS[0];
  ctx.lineWidth = 1.8;
  ctx.beginPath();
  sorted.forEach((p, i) => {
    const [px, py] = point(p);
    if (i) ctx.lineTo(px, py);
    else ctx.moveTo(px, py);
  });
  ctx.stroke();
  ctx.strokeStyle = SERIES_COLOURS[1];
  ctx.lineWidth = 1.5;
  for (const p of reference) {
    const [px, py] = point(p);
    ctx.beginPath();
    ctx.arc(px, py, 3.5, 0, 2 * Math.PI);
    ctx.stroke();
  }
}
