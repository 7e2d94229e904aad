// Play sessions written down in the recording format `smgdiff replay` reads (PROTOCOL.md
// section 8): a header line, then one timed event a line. A recording starts with a reset, so
// its frames begin at frame 0 from the seed in its header, as the replay's session does.
import { CLIENT, VERSION } from "./protocol.js";

export const FORMAT = "smgdiff-recording";
export const RECORDING_VERSION = "1.1";   // 1.1: a control may carry new_ball

// Rounded numbers keep the file small and readable; 6 decimals is far below what input means.
const round = (value) => Math.round(value * 1e6) / 1e6;

export class Recorder {
  // `feel`: the session's whole feel when recording starts (sent in the replay's hello).
  constructor({ seed, feel, fps, skills, name = "web-session", now = () => performance.now() / 1000 }) {
    this.now = now;
    this.began = now();
    this.header = {
      format: FORMAT, version: RECORDING_VERSION, name, created: new Date().toISOString().replace(/\.\d+Z$/, "Z"),
      client: CLIENT, seed, feel, expect: { protocol: VERSION, fps, skills },
    };
    this.events = [];
    this.skills = new Set();
  }

  get seconds() { return this.now() - this.began; }

  t() { return round(Math.max(this.seconds, this.events.length ? this.events[this.events.length - 1].t : 0)); }

  control({ direction, intensity, skill, frames, new_ball }) {
    this.skills.add(skill);
    const control = { direction: direction.map(round), intensity: round(intensity), skill, frames,
                      ...(new_ball ? { new_ball: true } : {}) };
    this.events.push({ t: this.t(), control });
  }

  config(feel) { this.events.push({ t: this.t(), config: feel }); }

  // The recording as JSON lines. Its assertions are ones any real session must pass: every
  // number finite, nothing under the ground, and every skill that was asked for played.
  text() {
    const header = { ...this.header, expect: { ...this.header.expect, skills: [...this.skills] },
                     assertions: { finite: true, min_height_m: -0.05, skills_played: [...this.skills] } };
    return [header, ...this.events].map((line) => JSON.stringify(line)).join("\n") + "\n";
  }
}

// A recording's text -> {header, events}; says which line is wrong, as `smgdiff replay` does.
export function parseRecording(text) {
  const lines = text.split("\n").map((line, i) => [i + 1, line]).filter(([, line]) => line.trim());
  if (lines.length === 0) throw new Error("the file is empty; a recording starts with a header line");
  const read = ([number, line]) => {
    try { return JSON.parse(line); } catch (error) { throw new Error(`line ${number}: not a JSON line (${error.message})`); }
  };
  const header = read(lines[0]);
  if (!header || header.format !== FORMAT) {
    throw new Error(`line ${lines[0][0]}: the first line must be a header with "format": "${FORMAT}"`);
  }
  if (String(header.version).split(".")[0] !== RECORDING_VERSION.split(".")[0]) {
    throw new Error(`recording format ${header.version}; this page reads ${RECORDING_VERSION.split(".")[0]}.x`);
  }
  const events = lines.slice(1).map((line) => {
    const event = read(line);
    const kinds = ["control", "config", "reset", "ping"].filter((kind) => kind in event);
    if (typeof event.t !== "number" || kinds.length !== 1) {
      throw new Error(`line ${line[0]}: an event needs t and one of control, config, reset, ping`);
    }
    return event;
  });
  return { header, events };
}

// Plays a parsed recording's events against the clock: `due(seconds)` returns the events whose
// time has come since the last call.
export class RecordingPlayer {
  constructor(recording) {
    this.recording = recording;
    this.next = 0;
  }

  get done() { return this.next >= this.recording.events.length; }

  due(seconds) {
    const events = [];
    while (!this.done && this.recording.events[this.next].t <= seconds) events.push(this.recording.events[this.next++]);
    return events;
  }
}
