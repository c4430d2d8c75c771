// A small JSON Schema validator for the subset schemars emits in case.schema.json:
// type (string or array, "integer" included), properties, required,
// additionalProperties (false or a schema), enum, const, minimum/maximum,
// exclusiveMinimum/exclusiveMaximum, minItems/maxItems, items (a schema or a
// tuple), prefixItems, $ref to "#/$defs/…" (and "#/definitions/…"), anyOf,
// oneOf, allOf, and the integer formats (uint32, uint64, int32, …).
//
// validate(schema, value) returns [{path, message}], with paths written the way
// the server writes them: "physics.heat.material.conductivity", "domain.min[0]".

const INT_RANGES = {
  uint8: [0, 255], uint16: [0, 65535], uint32: [0, 4294967295], uint64: [0, Number.MAX_SAFE_INTEGER],
  uint: [0, Number.MAX_SAFE_INTEGER],
  int8: [-128, 127], int16: [-32768, 32767], int32: [-2147483648, 2147483647],
  int64: [Number.MIN_SAFE_INTEGER, Number.MAX_SAFE_INTEGER],
};

function typeOf(value) {
  if (value === null) return 'null';
  if (Array.isArray(value)) return 'array';
  if (Number.isInteger(value)) return 'integer';
  return typeof value; // number, string, boolean, object
}

function matchesType(value, type) {
  const actual = typeOf(value);
  if (type === 'number') return actual === 'number' || actual === 'integer';
  return actual === type;
}

function join(path, key) {
  if (typeof key === 'number') return `${path}[${key}]`;
  return path ? `${path}.${key}` : key;
}

function show(v) {
  return JSON.stringify(v);
}

function deepEqual(a, b) {
  return JSON.stringify(a) === JSON.stringify(b);
}

export class Validator {
  constructor(root) {
    this.root = root;
  }

  resolve(ref) {
    const m = /^#\/(\$defs|definitions)\/(.+)$/.exec(ref);
    if (!m) throw new Error(`unsupported $ref ${ref}`);
    const target = this.root[m[1]]?.[m[2].replace(/~1/g, '/').replace(/~0/g, '~')];
    if (!target) throw new Error(`unknown $ref ${ref}`);
    return target;
  }

  /** All errors of `value` against `schema` at `path`. */
  check(schema, value, path, errors) {
    if (schema === true || schema === undefined) return errors;
    if (schema === false) {
      errors.push({ path, message: 'no value is allowed here' });
      return errors;
    }
    if (schema.$ref) {
      this.check(this.resolve(schema.$ref), value, path, errors);
    }

    if (schema.type !== undefined) {
      const types = Array.isArray(schema.type) ? schema.type : [schema.type];
      if (!types.some((t) => matchesType(value, t))) {
        errors.push({ path, message: `expected ${types.join(' or ')}, got ${typeOf(value)}` });
        return errors; // the rest would only repeat the mismatch
      }
    }
    if ('const' in schema && !deepEqual(schema.const, value)) {
      errors.push({ path, message: `must be ${show(schema.const)}` });
    }
    if (schema.enum && !schema.enum.some((e) => deepEqual(e, value))) {
      errors.push({ path, message: `must be one of ${schema.enum.map(show).join(', ')}` });
    }

    if (typeof value === 'number') this.checkNumber(schema, value, path, errors);
    if (Array.isArray(value)) this.checkArray(schema, value, path, errors);
    if (typeOf(value) === 'object') this.checkObject(schema, value, path, errors);

    if (schema.allOf) for (const sub of schema.allOf) this.check(sub, value, path, errors);
    if (schema.anyOf) this.checkAlternatives(schema.anyOf, value, path, errors, false);
    if (schema.oneOf) this.checkAlternatives(schema.oneOf, value, path, errors, true);
    return errors;
  }

  checkNumber(schema, value, path, errors) {
    const before = errors.length;
    if (schema.minimum !== undefined && value < schema.minimum) {
      errors.push({ path, message: `must be ≥ ${schema.minimum}, got ${value}` });
    }
    if (schema.maximum !== undefined && value > schema.maximum) {
      errors.push({ path, message: `must be ≤ ${schema.maximum}, got ${value}` });
    }
    if (typeof schema.exclusiveMinimum === 'number' && value <= schema.exclusiveMinimum) {
      errors.push({ path, message: `must be > ${schema.exclusiveMinimum}, got ${value}` });
    }
    if (typeof schema.exclusiveMaximum === 'number' && value >= schema.exclusiveMaximum) {
      errors.push({ path, message: `must be < ${schema.exclusiveMaximum}, got ${value}` });
    }
    const range = INT_RANGES[schema.format];
    if (range && errors.length === before) { // a minimum already said it
      if (!Number.isInteger(value)) errors.push({ path, message: `expected an integer (${schema.format}), got ${value}` });
      else if (value < range[0] || value > range[1]) {
        errors.push({ path, message: `must be a ${schema.format} (${range[0]}–${range[1]}), got ${value}` });
      }
    }
  }

  checkArray(schema, value, path, errors) {
    if (schema.minItems !== undefined && value.length < schema.minItems) {
      errors.push({ path, message: `needs at least ${schema.minItems} items, has ${value.length}` });
    }
    if (schema.maxItems !== undefined && value.length > schema.maxItems) {
      errors.push({ path, message: `takes at most ${schema.maxItems} items, has ${value.length}` });
    }
    // Tuples: draft 2020-12 prefixItems, or the older array form of items.
    const tuple = schema.prefixItems || (Array.isArray(schema.items) ? schema.items : null);
    const rest = Array.isArray(schema.items) ? schema.additionalItems : schema.items;
    value.forEach((item, i) => {
      if (tuple && i < tuple.length) this.check(tuple[i], item, join(path, i), errors);
      else if (rest !== undefined) this.check(rest, item, join(path, i), errors);
    });
  }

  checkObject(schema, value, path, errors) {
    const props = schema.properties || {};
    for (const key of schema.required || []) {
      if (!(key in value)) errors.push({ path: join(path, key), message: 'is required' });
    }
    for (const [key, item] of Object.entries(value)) {
      if (key in props) {
        this.check(props[key], item, join(path, key), errors);
      } else if (schema.additionalProperties === false) {
        const known = Object.keys(props);
        errors.push({
          path: join(path, key),
          message: `unknown field${known.length ? ` (expected one of ${known.join(', ')})` : ''}`,
        });
      } else if (typeof schema.additionalProperties === 'object') {
        this.check(schema.additionalProperties, item, join(path, key), errors);
      }
    }
  }

  /**
   * anyOf / oneOf. When no branch fits, report the errors of the closest branch:
   * the one that got furthest (deepest first error) with the fewest errors, so a
   * `{"moving_wall": [1]}` edge is reported as "moving_wall needs 2 items", not as
   * "must be one of …".
   */
  checkAlternatives(branches, value, path, errors, exactlyOne) {
    const results = branches.map((b) => this.check(b, value, path, []));
    const passing = results.filter((r) => r.length === 0).length;
    if (passing === 0) {
      const depth = (r) => Math.max(...r.map((e) => e.path.length));
      const score = (r) => [depth(r), -r.length];
      let best = results[0];
      for (const r of results.slice(1)) {
        const [d1, n1] = score(r);
        const [d0, n0] = score(best);
        if (d1 > d0 || (d1 === d0 && n1 > n0)) best = r;
      }
      if (depth(best) > path.length) errors.push(...best);
      else errors.push({ path, message: describeBranches(branches, this) });
    } else if (exactlyOne && passing > 1) {
      errors.push({ path, message: 'matches more than one of the allowed forms' });
    }
  }
}

/** "must be one of: "wall", an object with moving_wall, …" for an alternative that fit nothing. */
function describeBranches(branches, validator) {
  const parts = branches.map((b) => {
    const s = b.$ref ? validator.resolve(b.$ref) : b;
    if ('const' in s) return show(s.const);
    if (s.enum) return s.enum.map(show).join(', ');
    if (s.type === 'object' && s.required?.length) return `an object with ${s.required.join(', ')}`;
    if (s.type) return Array.isArray(s.type) ? s.type.join(' or ') : s.type;
    return 'another form';
  });
  return `must be one of: ${parts.join('; ')}`;
}

/** Validate `value` against the whole `schema`; [] when it fits. */
export function validate(schema, value) {
  return new Validator(schema).check(schema, value, '', []);
}
