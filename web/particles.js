// Particle view: WebGL points (one draw call for 100 000 particles), with a
// 2D-canvas fallback when WebGL is unavailable. Zoom (wheel, buttons), pan
// (drag, arrow keys), true aspect ratio.
//
// Colour: a value per particle mapped through a 256-entry colour table between
// [lo, hi]; wall particles (kind ≠ 0) are neutral grey, or hidden.

/** Control points of the colour map (dark blue → teal → green → yellow, perceptually ordered). */
const MAP_STOPS = [
  [0.0, [68, 1, 84]],
  [0.25, [59, 82, 139]],
  [0.5, [33, 145, 140]],
  [0.75, [94, 201, 98]],
  [1.0, [253, 231, 37]],
];

/** 256 × RGBA colour table, linear between the stops. */
export function colourTable() {
  const table = new Uint8Array(256 * 4);
  for (let i = 0; i < 256; i++) {
    const t = i / 255;
    let k = 0;
    while (k < MAP_STOPS.length - 2 && t > MAP_STOPS[k + 1][0]) k++;
    const [t0, c0] = MAP_STOPS[k];
    const [t1, c1] = MAP_STOPS[k + 1];
    const f = (t - t0) / (t1 - t0);
    for (let c = 0; c < 3; c++) table[4 * i + c] = Math.round(c0[c] + f * (c1[c] - c0[c]));
    table[4 * i + 3] = 255;
  }
  return table;
}
const TABLE = colourTable();
const WALL_GREY = [150, 150, 150];

/** CSS gradient of the colour map, for the colour bar. */
export function cssGradient(direction = 'to top') {
  const stops = MAP_STOPS.map(([t, c]) => `rgb(${c.join(',')}) ${(t * 100).toFixed(0)}%`);
  return `linear-gradient(${direction}, ${stops.join(', ')})`;
}

const VERTEX_SHADER = `
attribute vec2 a_pos;
attribute float a_value;
attribute float a_kind;
uniform vec2 u_center;     // world point at the canvas centre
uniform vec2 u_scale;      // world → clip scale per axis (aspect kept by the caller)
uniform vec2 u_range;      // colour range lo, hi
uniform float u_size;      // point size, px
uniform float u_hideWalls;
varying float v_t;
varying float v_wall;
void main() {
  v_wall = a_kind > 0.5 ? 1.0 : 0.0;
  v_t = clamp((a_value - u_range.x) / max(u_range.y - u_range.x, 1e-30), 0.0, 1.0);
  gl_Position = vec4((a_pos - u_center) * u_scale, 0.0, 1.0);
  if (v_wall > 0.5 && u_hideWalls > 0.5) gl_Position = vec4(2.0, 2.0, 2.0, 1.0); // off screen
  gl_PointSize = u_size;
}`;

const FRAGMENT_SHADER = `
precision mediump float;
uniform sampler2D u_table;
varying float v_t;
varying float v_wall;
void main() {
  vec2 d = gl_PointCoord - vec2(0.5);
  if (dot(d, d) > 0.25) discard;            // round points
  if (v_wall > 0.5) { gl_FragColor = vec4(${WALL_GREY.map((c) => (c / 255).toFixed(3)).join(', ')}, 1.0); return; }
  gl_FragColor = texture2D(u_table, vec2(v_t * (255.0 / 256.0) + 0.5 / 256.0, 0.5));
}`;

export class ParticleView {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas, { onViewChange, onDraw } = {}) {
    this.canvas = canvas;
    this.onViewChange = onViewChange || (() => {});
    this.onDraw = onDraw || (() => {});
    this.count = 0;
    this.lo = 0;
    this.hi = 1;
    this.hideWalls = false;
    this.bounds = null; // world box of the data {x0, y0, x1, y1}
    this.zoom = 1;
    this.center = null; // world point at the canvas centre
    this.spacing = 0.01; // typical particle spacing, m
    this.drawnPoints = 0;
    this.frame = 0;
    this.gl = null;
    this.mode = '2d';
    // localStorage "tait-renderer" = "2d" forces the fallback (testing, broken drivers).
    let force2d = false;
    try {
      force2d = localStorage.getItem('tait-renderer') === '2d';
    } catch {
      /* no storage */
    }
    try {
      this.gl = force2d ? null : canvas.getContext('webgl', { antialias: false, preserveDrawingBuffer: true });
    } catch {
      this.gl = null;
    }
    if (this.gl) {
      try {
        this.initGl();
        this.mode = 'webgl';
      } catch (err) {
        console.warn('WebGL set-up failed, using the 2D canvas', err);
        this.gl = null;
      }
    }
    if (!this.gl) this.ctx = canvas.getContext('2d');
    this.bindInput();
    this.resizeObserver = new ResizeObserver(() => this.requestDraw());
    this.resizeObserver.observe(canvas);
  }

  /** Stop observing the canvas (the page is going away). */
  destroy() {
    this.resizeObserver.disconnect();
    if (this.frame) cancelAnimationFrame(this.frame);
    this.frame = 0;
  }

  initGl() {
    const gl = this.gl;
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, VERTEX_SHADER));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, FRAGMENT_SHADER));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    this.prog = prog;
    this.loc = {};
    for (const name of ['a_pos', 'a_value', 'a_kind']) this.loc[name] = gl.getAttribLocation(prog, name);
    for (const name of ['u_center', 'u_scale', 'u_range', 'u_size', 'u_hideWalls', 'u_table']) {
      this.loc[name] = gl.getUniformLocation(prog, name);
    }
    this.buffers = { pos: gl.createBuffer(), value: gl.createBuffer(), kind: gl.createBuffer() };
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, 256, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE, TABLE);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    this.texture = tex;
  }

  /**
   * New particle data. x, y, values, kind are Float32Arrays of equal length
   * (kind may be null: every particle is fluid).
   */
  setData(x, y, values, kind, lo, hi) {
    this.count = x.length;
    this.x = x;
    this.y = y;
    this.values = values;
    this.kind = kind;
    this.lo = lo;
    this.hi = hi;
    if (!this.bounds) this.fitBounds();
    if (this.gl) {
      const gl = this.gl;
      const pos = new Float32Array(2 * this.count);
      for (let i = 0; i < this.count; i++) {
        pos[2 * i] = x[i];
        pos[2 * i + 1] = y[i];
      }
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.pos);
      gl.bufferData(gl.ARRAY_BUFFER, pos, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.value);
      gl.bufferData(gl.ARRAY_BUFFER, values, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.kind);
      gl.bufferData(gl.ARRAY_BUFFER, kind || new Float32Array(this.count), gl.DYNAMIC_DRAW);
    }
    this.requestDraw();
  }

  /** The view box from the data: the particles' bounding box, and their spacing. */
  fitBounds() {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < this.count; i++) {
      const xi = this.x[i], yi = this.y[i];
      if (!Number.isFinite(xi) || !Number.isFinite(yi)) continue;
      if (xi < x0) x0 = xi;
      if (xi > x1) x1 = xi;
      if (yi < y0) y0 = yi;
      if (yi > y1) y1 = yi;
    }
    if (x0 === Infinity) { x0 = 0; y0 = 0; x1 = 1; y1 = 1; }
    const w = Math.max(x1 - x0, 1e-9), h = Math.max(y1 - y0, 1e-9);
    this.bounds = { x0, y0, x1, y1 };
    // Particles fill the box about uniformly: spacing ≈ √(area / N), the smaller
    // side / N for a one-dimensional set.
    this.spacing = Math.min(Math.sqrt((w * h) / Math.max(this.count, 1)), Math.max(w, h) / 2);
    this.center = [(x0 + x1) / 2, (y0 + y1) / 2];
    this.zoom = 1;
  }

  resetView() {
    if (!this.bounds) return;
    const b = this.bounds;
    this.center = [(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2];
    this.zoom = 1;
    this.changed();
  }

  setRange(lo, hi) {
    this.lo = lo;
    this.hi = hi;
    this.requestDraw();
  }

  setHideWalls(hide) {
    this.hideWalls = hide;
    this.requestDraw();
  }

  /** Pixels per metre at zoom 1: the data box (with a margin) fits the canvas. */
  baseScale(width, height) {
    const b = this.bounds || { x0: 0, y0: 0, x1: 1, y1: 1 };
    const margin = 1.06;
    const w = Math.max(b.x1 - b.x0, 1e-9) * margin;
    const h = Math.max(b.y1 - b.y0, 1e-9) * margin;
    return Math.min(width / w, height / h);
  }

  /** Zoom by `factor` keeping the world point under canvas pixel (px, py) in place. */
  zoomBy(factor, px, py) {
    if (!this.center) return;
    const { width, height } = this.sizeCss();
    const s = this.baseScale(width, height) * this.zoom;
    if (px === undefined) { px = width / 2; py = height / 2; }
    const wx = this.center[0] + (px - width / 2) / s;
    const wy = this.center[1] - (py - height / 2) / s;
    this.zoom = Math.min(Math.max(this.zoom * factor, 0.2), 500);
    const s2 = this.baseScale(width, height) * this.zoom;
    this.center = [wx - (px - width / 2) / s2, wy + (py - height / 2) / s2];
    this.changed();
  }

  /** Pan by a number of CSS pixels. */
  panBy(dxPx, dyPx) {
    if (!this.center) return;
    const { width, height } = this.sizeCss();
    const s = this.baseScale(width, height) * this.zoom;
    this.center = [this.center[0] - dxPx / s, this.center[1] + dyPx / s];
    this.changed();
  }

  changed() {
    this.requestDraw();
    this.onViewChange(this);
  }

  sizeCss() {
    const r = this.canvas.getBoundingClientRect();
    return { width: Math.max(r.width, 1), height: Math.max(r.height, 1) };
  }

  bindInput() {
    const c = this.canvas;
    c.addEventListener('wheel', (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      this.zoomBy(Math.exp(-e.deltaY * 0.0015), e.clientX - r.left, e.clientY - r.top);
    }, { passive: false });
    let drag = null;
    c.addEventListener('pointerdown', (e) => {
      drag = { x: e.clientX, y: e.clientY };
      c.setPointerCapture(e.pointerId);
    });
    c.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.panBy(e.clientX - drag.x, e.clientY - drag.y);
      drag = { x: e.clientX, y: e.clientY };
    });
    const end = () => { drag = null; };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
    c.addEventListener('keydown', (e) => {
      const step = 40;
      const moves = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      if (moves[e.key]) {
        e.preventDefault();
        this.panBy(...moves[e.key]);
      } else if (e.key === '+' || e.key === '=') {
        e.preventDefault();
        this.zoomBy(1.25);
      } else if (e.key === '-' || e.key === '_') {
        e.preventDefault();
        this.zoomBy(0.8);
      } else if (e.key === '0' || e.key === 'Home') {
        e.preventDefault();
        this.resetView();
      }
    });
  }

  requestDraw() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = 0;
      this.draw();
    });
  }

  /** Draw now. Returns the number of points drawn. */
  draw() {
    const dpr = window.devicePixelRatio || 1;
    const { width, height } = this.sizeCss();
    const pw = Math.round(width * dpr), ph = Math.round(height * dpr);
    if (this.canvas.width !== pw || this.canvas.height !== ph) {
      this.canvas.width = pw;
      this.canvas.height = ph;
    }
    const scale = this.baseScale(width, height) * this.zoom; // CSS px per metre
    const sizePx = Math.min(Math.max(this.spacing * scale * dpr * 1.05, 1.5), 64);
    let walls = 0;
    if (this.kind) for (let i = 0; i < this.count; i++) if (this.kind[i] !== 0) walls++;
    this.drawnPoints = this.count === 0 ? 0 : this.count - (this.hideWalls ? walls : 0);
    if (this.gl) this.drawGl(pw, ph, scale * dpr, sizePx);
    else this.draw2d(pw, ph, scale * dpr, sizePx);
    this.onDraw(this.drawnPoints);
    return this.drawnPoints;
  }

  drawGl(pw, ph, scale, sizePx) {
    const gl = this.gl;
    gl.viewport(0, 0, pw, ph);
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    if (!this.count || !this.center) return;
    gl.useProgram(this.prog);
    const bind = (buffer, loc, size) => {
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
    };
    bind(this.buffers.pos, this.loc.a_pos, 2);
    bind(this.buffers.value, this.loc.a_value, 1);
    bind(this.buffers.kind, this.loc.a_kind, 1);
    gl.uniform2f(this.loc.u_center, this.center[0], this.center[1]);
    gl.uniform2f(this.loc.u_scale, (2 * scale) / pw, (2 * scale) / ph);
    gl.uniform2f(this.loc.u_range, this.lo, this.hi);
    gl.uniform1f(this.loc.u_size, sizePx);
    gl.uniform1f(this.loc.u_hideWalls, this.hideWalls ? 1 : 0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.uniform1i(this.loc.u_table, 0);
    gl.drawArrays(gl.POINTS, 0, this.count);
  }

  draw2d(pw, ph, scale, sizePx) {
    const ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#fff';
    ctx.fillRect(0, 0, pw, ph);
    if (!this.count || !this.center) return;
    const span = Math.max(this.hi - this.lo, 1e-30);
    const half = sizePx / 2;
    // Batch by colour index so fillStyle changes at most 257 times.
    const buckets = new Map();
    for (let i = 0; i < this.count; i++) {
      const wall = this.kind && this.kind[i] !== 0;
      if (wall && this.hideWalls) continue;
      const px = (this.x[i] - this.center[0]) * scale + pw / 2;
      const py = ph / 2 - (this.y[i] - this.center[1]) * scale;
      if (px < -half || py < -half || px > pw + half || py > ph + half) continue;
      const k = wall ? -1 : Math.min(255, Math.max(0, Math.floor(((this.values[i] - this.lo) / span) * 255.999)));
      let list = buckets.get(k);
      if (!list) buckets.set(k, (list = []));
      list.push(px - half, py - half);
    }
    for (const [k, list] of buckets) {
      ctx.fillStyle = k < 0 ? `rgb(${WALL_GREY.join(',')})` : `rgb(${TABLE[4 * k]},${TABLE[4 * k + 1]},${TABLE[4 * k + 2]})`;
      for (let j = 0; j < list.length; j += 2) ctx.fillRect(list[j], list[j + 1], sizePx, sizePx);
    }
  }
}
