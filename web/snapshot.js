// Snapshot frames, in the binary layout of api/ws-protocol.md:
//
//   u32 LE  H, the header length
//   H bytes UTF-8 JSON {"type":"snapshot","job","seq","data":{step,time,count,total,
//           encoding:"f32le", arrays:[{name,unit},…]}}, space-padded so 4 + H ≡ 0 (mod 4)
//   then    one f32 LE array of `count` values per entry of `arrays`, in order
//
// The same decoder serves the live stream and the replay endpoint
// (GET /jobs/{id}/snapshots/{i}). JSON snapshots (format=json) are normalised to
// the same shape so the renderer sees one thing.

/**
 * @typedef {object} Snapshot
 * @property {number} step
 * @property {number} time
 * @property {number} count   points in this frame
 * @property {number} total   particles in the run
 * @property {number|null} seq
 * @property {Object<string, Float32Array>} arrays   x, y, and the fields (maybe `kind`)
 * @property {Object<string, string>} units          unit per array name
 * @property {string[]} names                          array names in frame order
 */

const decoder = new TextDecoder('utf-8');

/** Decode one binary snapshot frame. Throws on a malformed frame. */
export function decodeBinarySnapshot(buffer) {
  if (!(buffer instanceof ArrayBuffer)) throw new Error('snapshot frame is not an ArrayBuffer');
  if (buffer.byteLength < 4) throw new Error('snapshot frame shorter than its length prefix');
  const headerLength = new DataView(buffer).getUint32(0, true);
  if (4 + headerLength > buffer.byteLength) throw new Error('snapshot header runs past the frame');
  const message = JSON.parse(decoder.decode(new Uint8Array(buffer, 4, headerLength)));
  const data = message.data || {};
  if (data.encoding && data.encoding !== 'f32le') throw new Error(`unknown snapshot encoding ${data.encoding}`);
  const count = data.count >>> 0;
  const specs = data.arrays || [];
  const start = 4 + headerLength;
  const expected = start + 4 * count * specs.length;
  if (buffer.byteLength < expected) {
    throw new Error(`snapshot frame is ${buffer.byteLength} bytes, expected ${expected}`);
  }
  const littleEndianHost = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;
  const arrays = {};
  const units = {};
  specs.forEach((spec, i) => {
    const offset = start + 4 * count * i;
    let values;
    if (littleEndianHost && offset % 4 === 0) {
      values = new Float32Array(buffer, offset, count); // a view, no copy
    } else {
      const view = new DataView(buffer, offset, 4 * count);
      values = new Float32Array(count);
      for (let k = 0; k < count; k++) values[k] = view.getFloat32(4 * k, true);
    }
    arrays[spec.name] = values;
    units[spec.name] = spec.unit || '';
  });
  return {
    step: data.step,
    time: data.time,
    count,
    total: data.total ?? count,
    seq: message.seq ?? null,
    job: message.job ?? null,
    arrays,
    units,
    names: specs.map((s) => s.name),
  };
}

/** Normalise a JSON `snapshot` message (format=json) to the binary decoder's shape. */
export function fromJsonSnapshot(message) {
  const d = message.data || {};
  const arrays = { x: Float32Array.from(d.x || []), y: Float32Array.from(d.y || []) };
  const units = { x: d.units?.x || 'm', y: d.units?.y || 'm' };
  const names = ['x', 'y'];
  if (Array.isArray(d.z)) { // a 3D state: z, drawn as a colourable field of the x–y view
    arrays.z = Float32Array.from(d.z);
    units.z = d.units?.z || 'm';
    names.push('z');
  }
  for (const [name, values] of Object.entries(d.fields || {})) {
    arrays[name] = Float32Array.from(values);
    units[name] = d.units?.[name] || '';
    names.push(name);
  }
  return {
    step: d.step, time: d.time, count: d.count ?? arrays.x.length, total: d.total ?? arrays.x.length,
    seq: message.seq ?? null, job: message.job ?? null, arrays, units, names,
  };
}

/**
 * The colourable fields of a snapshot: every array but x, y and kind, plus
 * "speed" (√(vx² + vy²)) when both velocity components are there.
 * @returns {{name: string, unit: string, label: string}[]}
 */
export function fieldsOf(snapshot) {
  const out = [];
  const a = snapshot.arrays;
  if (a.vx && a.vy) out.push({ name: 'speed', unit: snapshot.units.vx || '', label: 'speed |v|' });
  for (const name of snapshot.names) {
    if (name === 'x' || name === 'y' || name === 'kind') continue;
    out.push({ name, unit: snapshot.units[name] || '', label: name });
  }
  return out;
}

/** The values of one field (speed computed and cached on the snapshot). */
export function fieldValues(snapshot, name) {
  if (name === 'speed') {
    if (!snapshot.arrays.__speed) {
      const { vx, vy } = snapshot.arrays;
      const s = new Float32Array(vx.length);
      for (let i = 0; i < vx.length; i++) s[i] = Math.hypot(vx[i], vy[i]);
      snapshot.arrays.__speed = s;
    }
    return snapshot.arrays.__speed;
  }
  return snapshot.arrays[name] || null;
}

/**
 * Min and max of `values` over the fluid particles only (kind absent or 0),
 * skipping non-finite values. Falls back to [0, 1] for an empty set and widens
 * a flat range so the colour map has some span.
 */
export function fluidRange(values, kind) {
  let lo = Infinity;
  let hi = -Infinity;
  for (let i = 0; i < values.length; i++) {
    if (kind && kind[i] !== 0) continue;
    const v = values[i];
    if (!Number.isFinite(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (lo === Infinity) return [0, 1];
  if (hi - lo < 1e-12 * Math.max(1, Math.abs(lo))) {
    const pad = Math.abs(lo) * 0.01 || 0.5;
    return [lo - pad, hi + pad];
  }
  return [lo, hi];
}

/**
 * The z slices of a 3D snapshot's view: the distinct z of its fluid particles (a lattice's
 * planes) when there are at most `maxLevels` of them, else `maxLevels` equal slabs over their
 * range; each with the half-thickness that keeps neighbouring slices apart. `null` for a 2D
 * snapshot (no z array).
 * @returns {{levels: number[], half: number} | null}
 */
export function zSlices(z, kind, maxLevels = 256) {
  if (!z || z.length === 0) return null;
  const seen = new Set();
  let lo = Infinity, hi = -Infinity;
  for (let i = 0; i < z.length; i++) {
    if (kind && kind[i] !== 0) continue;
    const v = z[i];
    if (!Number.isFinite(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
    if (seen.size <= maxLevels) seen.add(v);
  }
  if (lo === Infinity) return null;
  if (seen.size <= maxLevels) {
    const levels = [...seen].sort((a, b) => a - b);
    let gap = Infinity;
    for (let k = 1; k < levels.length; k++) gap = Math.min(gap, levels[k] - levels[k - 1]);
    const half = Number.isFinite(gap) ? gap / 2 : Math.max(Math.abs(lo), 1) * 1e-6;
    return { levels, half };
  }
  const step = (hi - lo) / maxLevels;
  return { levels: Array.from({ length: maxLevels }, (_, k) => lo + (k + 0.5) * step), half: step / 2 };
}

/** Indices of the particles (fluid and walls) with |z − level| < half. */
export function sliceIndices(z, level, half) {
  const out = [];
  for (let i = 0; i < z.length; i++) if (Math.abs(z[i] - level) < half) out.push(i);
  return out;
}

/** `arr` at `idx`, as a Float32Array (null stays null). */
export function pick(arr, idx) {
  if (!arr) return null;
  const out = new Float32Array(idx.length);
  for (let k = 0; k < idx.length; k++) out[k] = arr[idx[k]];
  return out;
}

