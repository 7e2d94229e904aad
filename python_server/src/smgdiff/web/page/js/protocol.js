// The protocol 1.x client (protocol/PROTOCOL.md) over a WebSocket: messages built in their
// canonical form, float arrays read into Float32Arrays, and a link that says hello, reconnects
// (resuming its session) and times every request's round trip.
import { decode, encode, f64 } from "./msgpack.js";

export const VERSION = "1.2";   // 1.1: welcome.feel_schema, which the feel panel reads; 1.2: control.new_ball, welcome.skill_table (input.js)
export const CLIENT = "smgdiff-web 0.1.0";

// -- messages: keys in the order PROTOCOL.md lists them; floats marked where they may be whole --

export function hello({ version = VERSION, client = CLIENT, token, seed = 0, feel, resume } = {}) {
  return { type: "hello", version, client, token, seed, feel: feel && feelToWire(feel), resume };
}

// `new_ball`: true asks for a new ball at the player's feet before these frames (1.2); left out otherwise.
export function control({ seq, time, direction, intensity, skill, frames = 1, new_ball }) {
  return { type: "control", seq, time: f64(time), direction: direction.map(f64), intensity: f64(intensity), skill, frames,
           ...(new_ball ? { new_ball: true } : {}) };
}

export function config({ seq, feel }) { return { type: "config", seq, feel: feelToWire(feel) }; }
export function reset({ seq, seed }) { return { type: "reset", seq, seed }; }
export function ping({ seq, time }) { return { type: "ping", seq, time: f64(time) }; }
export function bye() { return { type: "bye" }; }

// Feel changes: speeds are (slowest, fastest) pairs of floats; any other whole number is sent as
// an integer (the server takes integers for float fields), unless `floatFields` names it.
export function feelToWire(feel, floatFields = new Set()) {
  const wire = {};
  for (const [name, value] of Object.entries(feel)) {
    if (name === "speeds") {
      wire.speeds = Object.fromEntries(Object.entries(value).map(([skill, pair]) => [skill, pair.map(f64)]));
    } else {
      wire[name] = typeof value === "number" && floatFields.has(name) ? f64(value) : value;
    }
  }
  return wire;
}

export function encodeMessage(message) { return encode(message); }

// A server message with every float array {shape, data: bin} turned into {shape, data: Float32Array}.
export function decodeMessage(bytes) {
  const message = decode(bytes);
  if (message === null || typeof message !== "object" || Array.isArray(message) || typeof message.type !== "string") {
    throw new TypeError("a server message must be a map with a type");
  }
  return floatArrays(message);
}

function floatArrays(value) {
  if (Array.isArray(value)) return value.map(floatArrays);
  if (value === null || typeof value !== "object" || value instanceof Uint8Array) return value;
  if (Array.isArray(value.shape) && value.data instanceof Uint8Array) {
    const count = value.shape.reduce((a, b) => a * b, 1);
    if (value.data.length !== count * 4) {
      throw new RangeError(`float array of shape ${value.shape} has ${value.data.length} bytes`);
    }
    // Little-endian float32 on the wire; every browser this page runs in is little-endian, and the
    // decoder's copy is aligned, so this is the one block copy PROTOCOL.md promises.
    return { shape: value.shape, data: new Float32Array(value.data.buffer, value.data.byteOffset, count) };
  }
  return Object.fromEntries(Object.entries(value).map(([key, item]) => [key, floatArrays(item)]));
}

// -- the link ---------------------------------------------------------------------------------

const RETRY_S = [0.5, 1, 2, 4];           // waits between reconnection tries, the last repeating
const GIVE_UP = new Set(["version_mismatch", "unauthorized"]);   // refusals another try cannot mend

// The wait a `rate_limited` hello asks for: the backoff's next step, or longer where the server's
// message names a longer wait ("... try again in 1.9 s": the wrong-token throttle, PROTOCOL.md
// section 7; the text is for people, so a message without it still gets the backoff).
export function throttleWaitS(message, tries) {
  const named = /try again in ([0-9]+(?:\.[0-9]+)?) s/.exec(message ?? "");
  return Math.max(RETRY_S[Math.min(tries, RETRY_S.length - 1)], named ? Number(named[1]) : 0);
}

// Events (each a callback in `handlers`):
//   status(state, detail): "connecting", "open" (welcome; detail.resumed), "restarted" (the server
//     no longer had our session: a new one began), "lost" (will retry), "refused" (fatal error,
//     detail.code), "unreachable" (no server answers; will retry), "throttled" (the hello was
//     answered rate_limited and not acted on: it is sent again on the same connection after
//     detail.wait_s seconds; detail.message is the server's)
//   message(message): every server message after the welcome, `error` included
export class ServerLink {
  constructor(url, { seed = 0, feel, token, handlers = {}, WebSocketClass = WebSocket } = {}) {
    this.url = url;
    this.hello = { seed, feel, token };
    this.handlers = handlers;
    this.WebSocketClass = WebSocketClass;
    this.welcome = null;
    this.session = null;
    this.seq = 0;
    this.sent = new Map();            // seq -> performance.now() when sent
    this.roundTrips = [];             // the last RTT_WINDOW round trips, ms
    this.tries = 0;
    this.closed = false;
    this.socket = null;
    this.retryTimer = null;
    this.helloTimer = null;           // a throttled hello waiting to be sent again
    this.throttles = 0;               // rate_limited hellos since the last welcome
  }

  emit(name, ...args) { if (this.handlers[name]) this.handlers[name](...args); }

  get ready() { return this.socket !== null && this.socket.readyState === 1 && this.welcome !== null; }

  // `retrying`: a reconnection try, which leaves the "lost" or "unreachable" notice shown.
  connect(retrying = false) {
    this.closed = false;
    if (!retrying) this.emit("status", "connecting", { url: this.url });
    const socket = new this.WebSocketClass(this.url);
    socket.binaryType = "arraybuffer";
    this.socket = socket;
    let opened = false;
    socket.onopen = () => {
      opened = true;
      this.tries = 0;
      this.welcome = null;
      this.sent.clear();
      this.sendHello(socket);
    };
    socket.onmessage = (event) => this.receive(new Uint8Array(event.data));
    socket.onclose = () => {
      if (this.socket !== socket) return;
      this.socket = null;
      this.welcome = null;
      if (this.closed) return;
      this.emit("status", opened ? "lost" : "unreachable", { url: this.url });
      this.retry();
    };
  }

  sendHello(socket) {
    socket.send(encodeMessage(hello({ ...this.hello, resume: this.session ?? undefined })));
  }

  // A hello answered rate_limited was not acted on and the connection stays open (PROTOCOL.md
  // section 7): the same hello goes again on it after the backoff, as a full server is asked again.
  helloThrottled(message) {
    const socket = this.socket;
    const wait = throttleWaitS(message.message, this.throttles++);
    this.emit("status", "throttled", { wait_s: wait, message: message.message });
    clearTimeout(this.helloTimer);
    this.helloTimer = setTimeout(() => {
      this.helloTimer = null;
      if (!this.closed && this.socket === socket && socket.readyState === 1 && this.welcome === null) this.sendHello(socket);
    }, wait * 1000);
  }

  retry() {
    if (this.closed || this.retryTimer !== null) return;
    const wait = RETRY_S[Math.min(this.tries++, RETRY_S.length - 1)];
    this.retryTimer = setTimeout(() => { this.retryTimer = null; this.connect(true); }, wait * 1000);
  }

  receive(bytes) {
    let message;
    try {
      message = decodeMessage(bytes);
    } catch (error) {
      console.error("unreadable server message", error);
      return;
    }
    const started = this.sent.get(message.seq);
    if (started !== undefined) {
      this.sent.delete(message.seq);
      this.roundTrips.push(performance.now() - started);
      if (this.roundTrips.length > RTT_WINDOW) this.roundTrips.shift();
    }
    if (message.type === "welcome") {
      this.throttles = 0;
      const restarted = this.session !== null && !message.resumed;
      this.welcome = message;
      this.session = message.session;
      this.emit("status", restarted ? "restarted" : "open", { resumed: message.resumed, welcome: message });
      return;
    }
    if (message.type === "error" && message.fatal) {
      this.emit("status", "refused", { code: message.code, message: message.message });
      if (GIVE_UP.has(message.code)) this.closed = true;   // server_full and idle_timeout try again
      if (message.code === "idle_timeout") this.session = null;
    } else if (message.type === "error" && message.code === "rate_limited" && this.welcome === null) {
      this.helloThrottled(message);   // before the welcome the only request out is the hello
    }
    this.emit("message", message);
  }

  // Sends a request built by `build(seq)`; returns its seq (null when there is no session).
  request(build) {
    if (!this.ready) return null;
    const seq = this.seq;
    this.seq = (this.seq + 1) % 2 ** 32;
    this.sent.set(seq, performance.now());
    this.socket.send(encodeMessage(build(seq)));
    return seq;
  }

  // Round trip in ms: the median of the recent ones (a single slow reply does not move it).
  get roundTripMs() {
    if (this.roundTrips.length === 0) return null;
    const sorted = [...this.roundTrips].sort((a, b) => a - b);
    return sorted[Math.floor(sorted.length / 2)];
  }

  // Ends the session and stops reconnecting; `forget` also drops the session id (a fresh start).
  close(forget = true) {
    this.closed = true;
    if (this.retryTimer !== null) { clearTimeout(this.retryTimer); this.retryTimer = null; }
    clearTimeout(this.helloTimer);
    this.helloTimer = null;
    if (this.ready) this.socket.send(encodeMessage(bye()));
    if (this.socket) this.socket.close();
    this.socket = null;
    this.welcome = null;
    if (forget) this.session = null;
  }
}

const RTT_WINDOW = 30;
