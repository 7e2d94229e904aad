// msgpack, as protocol/PROTOCOL.md section 3 uses it: encode in the canonical form (shortest
// integers, float64 for every non-integer, str and bin types, keys in insertion order), decode
// any valid msgpack. JavaScript has one number type, so a number that must travel as a float
// although it is whole (a speed of 5.0) is wrapped: f64(5).

export class Float64 {
  constructor(value) { this.value = value; }
}

export const f64 = (value) => new Float64(value);

const utf8 = new TextEncoder();
const fromUtf8 = new TextDecoder("utf-8", { fatal: true });

class Writer {
  constructor() { this.bytes = new Uint8Array(256); this.view = new DataView(this.bytes.buffer); this.length = 0; }

  reserve(count) {
    if (this.length + count <= this.bytes.length) return;
    const grown = new Uint8Array(Math.max(this.bytes.length * 2, this.length + count));
    grown.set(this.bytes.subarray(0, this.length));
    this.bytes = grown;
    this.view = new DataView(grown.buffer);
  }

  byte(value) { this.reserve(1); this.bytes[this.length++] = value; }
  uint16(value) { this.reserve(2); this.view.setUint16(this.length, value); this.length += 2; }
  uint32(value) { this.reserve(4); this.view.setUint32(this.length, value); this.length += 4; }
  raw(bytes) { this.reserve(bytes.length); this.bytes.set(bytes, this.length); this.length += bytes.length; }

  // The shortest of the sized forms: `codes` are the 8-, 16- and 32-bit length markers.
  sized(length, codes) {
    if (length < 0x100 && codes[0] !== null) { this.byte(codes[0]); this.byte(length); }
    else if (length < 0x10000) { this.byte(codes[1]); this.uint16(length); }
    else { this.byte(codes[2]); this.uint32(length); }
  }
}

function writeInteger(out, value) {
  if (value >= 0) {
    if (value < 0x80) return out.byte(value);
    if (value < 0x100) { out.byte(0xcc); return out.byte(value); }
    if (value < 0x10000) { out.byte(0xcd); return out.uint16(value); }
    if (value < 0x100000000) { out.byte(0xce); return out.uint32(value); }
    out.byte(0xcf); out.reserve(8); out.view.setBigUint64(out.length, BigInt(value)); out.length += 8;
    return;
  }
  if (value >= -32) return out.byte(value & 0xff);
  if (value >= -0x80) { out.byte(0xd0); out.reserve(1); out.view.setInt8(out.length, value); out.length += 1; return; }
  if (value >= -0x8000) { out.byte(0xd1); out.reserve(2); out.view.setInt16(out.length, value); out.length += 2; return; }
  if (value >= -0x80000000) { out.byte(0xd2); out.reserve(4); out.view.setInt32(out.length, value); out.length += 4; return; }
  out.byte(0xd3); out.reserve(8); out.view.setBigInt64(out.length, BigInt(value)); out.length += 8;
}

function writeFloat(out, value) {
  out.byte(0xcb); out.reserve(8); out.view.setFloat64(out.length, value); out.length += 8;
}

function write(out, value) {
  if (value === null || value === undefined) return out.byte(0xc0);
  if (value === true) return out.byte(0xc3);
  if (value === false) return out.byte(0xc2);
  if (value instanceof Float64) return writeFloat(out, value.value);
  if (typeof value === "number") {
    return Number.isSafeInteger(value) ? writeInteger(out, value) : writeFloat(out, value);
  }
  if (typeof value === "string") {
    const bytes = utf8.encode(value);
    if (bytes.length < 32) out.byte(0xa0 | bytes.length); else out.sized(bytes.length, [0xd9, 0xda, 0xdb]);
    return out.raw(bytes);
  }
  if (value instanceof Uint8Array) { out.sized(value.length, [0xc4, 0xc5, 0xc6]); return out.raw(value); }
  if (Array.isArray(value)) {
    if (value.length < 16) out.byte(0x90 | value.length); else out.sized(value.length, [null, 0xdc, 0xdd]);
    for (const item of value) write(out, item);
    return;
  }
  if (typeof value === "object") {
    const keys = Object.keys(value).filter((key) => value[key] !== undefined);
    if (keys.length < 16) out.byte(0x80 | keys.length); else out.sized(keys.length, [null, 0xde, 0xdf]);
    for (const key of keys) { write(out, key); write(out, value[key]); }
    return;
  }
  throw new TypeError(`msgpack cannot encode a ${typeof value}`);
}

export function encode(value) {
  const out = new Writer();
  write(out, value);
  return out.bytes.slice(0, out.length);
}

class Reader {
  constructor(bytes) {
    this.bytes = bytes;
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    this.offset = 0;
  }

  take(count) {
    if (this.offset + count > this.bytes.length) throw new RangeError("msgpack value cut short");
    const at = this.offset;
    this.offset += count;
    return at;
  }

  uint8() { return this.bytes[this.take(1)]; }
  uint16() { return this.view.getUint16(this.take(2)); }
  uint32() { return this.view.getUint32(this.take(4)); }
  slice(count) { const at = this.take(count); return this.bytes.slice(at, at + count); }
  string(count) { const at = this.take(count); return fromUtf8.decode(this.bytes.subarray(at, at + count)); }
  array(count) { const items = []; for (let i = 0; i < count; i++) items.push(this.value()); return items; }

  map(count) {
    const map = {};
    for (let i = 0; i < count; i++) {
      const key = this.value();
      if (typeof key !== "string") throw new TypeError("msgpack map keys must be strings here");
      map[key] = this.value();
    }
    return map;
  }

  bigint(signed) {
    const at = this.take(8);
    const value = signed ? this.view.getBigInt64(at) : this.view.getBigUint64(at);
    if (value > BigInt(Number.MAX_SAFE_INTEGER) || value < BigInt(Number.MIN_SAFE_INTEGER)) {
      throw new RangeError(`integer ${value} is beyond what a JavaScript number holds exactly`);
    }
    return Number(value);
  }

  value() {
    const code = this.uint8();
    if (code < 0x80) return code;
    if (code >= 0xe0) return code - 0x100;
    if ((code & 0xf0) === 0x80) return this.map(code & 0x0f);
    if ((code & 0xf0) === 0x90) return this.array(code & 0x0f);
    if ((code & 0xe0) === 0xa0) return this.string(code & 0x1f);
    switch (code) {
      case 0xc0: return null;
      case 0xc2: return false;
      case 0xc3: return true;
      case 0xc4: return this.slice(this.uint8());
      case 0xc5: return this.slice(this.uint16());
      case 0xc6: return this.slice(this.uint32());
      case 0xca: return this.view.getFloat32(this.take(4));
      case 0xcb: return this.view.getFloat64(this.take(8));
      case 0xcc: return this.uint8();
      case 0xcd: return this.uint16();
      case 0xce: return this.uint32();
      case 0xcf: return this.bigint(false);
      case 0xd0: return this.view.getInt8(this.take(1));
      case 0xd1: return this.view.getInt16(this.take(2));
      case 0xd2: return this.view.getInt32(this.take(4));
      case 0xd3: return this.bigint(true);
      case 0xd9: return this.string(this.uint8());
      case 0xda: return this.string(this.uint16());
      case 0xdb: return this.string(this.uint32());
      case 0xdc: return this.array(this.uint16());
      case 0xdd: return this.array(this.uint32());
      case 0xde: return this.map(this.uint16());
      case 0xdf: return this.map(this.uint32());
      default: throw new TypeError(`msgpack type 0x${code.toString(16)} is not used by the protocol`);
    }
  }
}

// One msgpack value from `bytes` (a Uint8Array); bin values come back as Uint8Array copies.
export function decode(bytes) {
  const reader = new Reader(bytes);
  const value = reader.value();
  if (reader.offset !== bytes.length) throw new RangeError(`${bytes.length - reader.offset} bytes after the value`);
  return value;
}
