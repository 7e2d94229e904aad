// The page: wires the input, the link to the server, the playback, the drawing, the feel panel
// and recording together, once per animation frame. Each of those lives in its own module;
// this one only decides what happens when. `window.smgdiff` exposes the state (the browser
// tests read it, and it helps when debugging by hand).
import { FollowCamera } from "./camera.js";
import { FeelPanel, PAGE_FEEL } from "./feel.js";
import { Hud } from "./hud.js";
import { Devices, InputMapper, inputHelp, skillButtons, skillTableOf } from "./input.js";
import { Playback, Skeleton, leadFrames } from "./playback.js";
import { ServerLink, config, control, ping, reset } from "./protocol.js";
import { Recorder, RecordingPlayer, parseRecording } from "./recording.js";

const MAX_CONTROLS_IN_FLIGHT = 3;   // pipelined controls; more would only queue at the server
const PING_EVERY_S = 5;             // keeps the session alive while nothing else is sent
// Longest render step played: playback keeps time down to 4 render frames a second, and a
// stalled tab resumes without a jump.
const MAX_STEP_S = 0.25;

const params = new URLSearchParams(location.hash.slice(1));
const element = (id) => document.getElementById(id);
const hud = new Hud(element("hud"), element("banner"));
const camera = new FollowCamera();
camera.attach(element("view"));
const devices = new Devices();

const state = {
  link: null, welcome: null, skeleton: null, playback: null, mapper: null, scene: null, panel: null,
  feel: null, inFlight: new Set(), resetPending: null, lastFrames: null, pose: null, positions: null,
  input: { direction: [0, 0], intensity: 0, skill: "stand" }, recorder: null, recording: null,
  replay: null, replayClock: 0, acknowledged: [], errors: [], restarts: 0, sessions: 0, status: "connecting",
  timings: { tick_ms: 0, model_ms: 0, batch: 0 }, generation: { model_ms: 0, batch: 0 },
  renderFps: 0, ticks: 0, lastPing: 0, frameError: null, newBallWanted: false,
};
window.smgdiff = { state, camera, devices };

function start() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/`;
  state.link = new ServerLink(url, {
    seed: Number(params.get("seed") || 0), token: params.get("token") || undefined, feel: PAGE_FEEL,
    handlers: { status: onStatus, message: onMessage },
  });
  state.link.connect();
  requestAnimationFrame(frame);
}

async function onStatus(status, detail) {
  state.status = status;
  if (status === "unreachable" && detail.url) {
    // A page that loaded but whose WebSocket fails: the server is up and refuses the handshake
    // (an Origin it does not allow), or it has gone. The page's own address tells which.
    try {
      await fetch(location.href, { cache: "no-store" });
      const why = "the page loads, so the server refused the WebSocket: is this page served by it, " +
        "or is its Origin allowed with --origin?";
      detail = { ...detail, url: `${detail.url} (${why})` };
    } catch { /* the server is gone: the plain message says so */ }
  }
  hud.status(status, detail);
  if (status === "open" || status === "restarted") onWelcome(detail.welcome, status === "restarted" || !detail.resumed);
}

// A welcome: the first builds the player from the skeleton it describes (and then the scene);
// a new session (not a resumed one) starts playback from frame 0.
function onWelcome(welcome, fresh) {
  state.sessions += 1;
  if (fresh && state.welcome !== null) state.restarts += 1;
  state.welcome = welcome;
  state.feel = welcome.feel;
  state.inFlight.clear();
  if (state.skeleton === null) {
    state.skeleton = new Skeleton(welcome);
    const table = skillTableOf(welcome);
    state.mapper = new InputMapper(table);
    devices.buttons = skillButtons(table);
    showInputHelp(inputHelp(table, devices.buttons));
    state.playback = new Playback(welcome.fps);
    loadScene(welcome);
  } else if (fresh) {
    state.playback.reset();
    stopRecording(false);
  } else {
    state.playback.requested = state.playback.newest + 1;   // what was in flight when the link broke is lost
  }
  state.panel = new FeelPanel(element("feel"), welcome, sendFeel);
}

// The keys line of the panel: which key plays which of the server's skills.
function showInputHelp(help) {
  const line = element("keys");
  line.replaceChildren();
  for (const [keys, what] of help.keys) {
    const bold = document.createElement("b");
    bold.textContent = keys;
    line.append(bold, ` ${what} · `);
  }
  line.append(`drag orbit · wheel zoom. A gamepad works too: ${help.pad}.`);
}

// three.js loads on its own: the session plays (and the tests read its state) meanwhile.
async function loadScene(welcome) {
  try {
    const { Scene } = await import("./scene.js");
    state.scene = new Scene(element("view"), state.skeleton, welcome.ball_radius);
    resize();
  } catch (error) {
    hud.status("refused", { code: "no 3D", message: `this browser cannot draw the scene (${error.message})` });
  }
}

function onMessage(message) {
  state.inFlight.delete(message.seq);
  if (message.type === "frames") {
    if (state.resetPending !== null) return;   // frames asked for before a reset
    state.lastFrames = message;
    state.timings = message.timings;
    if (message.timings.batch > 0) state.generation = message.timings;   // the last reply that generated
    state.playback.push(message);
  } else if (message.type === "ready" && message.seq === state.resetPending) {
    state.resetPending = null;
    state.playback.reset();
    state.inFlight.clear();
    if (state.onReady) { const then = state.onReady; state.onReady = null; then(); }
  } else if (message.type === "configured") {
    state.feel = message.feel;
    state.acknowledged.push({ seq: message.seq, feel: message.feel });
    state.panel?.show(message.feel, "acknowledged by the server");
  } else if (message.type === "error") {
    state.errors.push(message);
    if (message.code === "bad_config") state.panel?.show(state.feel, message.message);
    else if (!message.fatal) console.warn(`server: ${message.code}: ${message.message}`);
  }
}

function sendFeel(changes) {
  const seq = state.link.request((seq) => config({ seq, feel: changes }));
  if (seq !== null && state.recorder) state.recorder.config(changes);
}

// Back to frame 0; `then` runs once the server's `ready` arrives.
function sendReset(seed, then = null) {
  state.onReady = then;
  state.resetPending = state.link.request((seq) => reset({ seq, seed }));
}

// -- recording and replaying ----------------------------------------------------------------------

function startRecording() {
  const seed = state.welcome.seed;
  sendReset(seed, () => {
    state.recorder = new Recorder({ seed, feel: state.feel, fps: state.welcome.fps, skills: [] });
    element("record").textContent = "■ stop and save";
    element("record").setAttribute("aria-pressed", "true");
    element("record-status").textContent = "recording…";
  });
}

function stopRecording(save = true) {
  const recorder = state.recorder;
  state.recorder = null;
  element("record").textContent = "● record";
  element("record").setAttribute("aria-pressed", "false");
  if (!recorder || !save) return;
  state.recording = recorder.text();
  const link = document.createElement("a");
  link.href = URL.createObjectURL(new Blob([state.recording], { type: "application/x-ndjson" }));
  link.download = `smgdiff-${recorder.header.created.replace(/[:]/g, "-")}.jsonl`;
  link.click();
  element("record-status").textContent = `saved ${link.download} (${recorder.events.length} events, ` +
    `${recorder.seconds.toFixed(1)} s): replay it with \`smgdiff replay ${link.download} --server ws://${location.host}\``;
}

function startReplay(text) {
  let recording;
  try {
    recording = parseRecording(text);
  } catch (error) {
    element("record-status").textContent = `cannot replay this file: ${error.message}`;
    return;
  }
  stopRecording(false);
  sendReset(recording.header.seed, () => {
    if (recording.header.feel) sendFeel(recording.header.feel);
    state.replay = new RecordingPlayer(recording);
    state.replayClock = 0;
    const name = recording.header.name || "a recording";
    element("record-status").textContent = `replaying ${name} (${recording.events.length} events)…`;
  });
}

// The recording's events that are due: controls are sent as recorded (their frame counts keep
// the playback fed), input from the devices is ignored meanwhile.
function replayStep(seconds) {
  state.replayClock += seconds;
  for (const event of state.replay.due(state.replayClock)) {
    if (event.control) {
      state.input = event.control;
      state.playback.requested += event.control.frames ?? 1;
      sendControl({ ...event.control, frames: event.control.frames ?? 1 });
    } else if (event.config) sendFeel(event.config);
    else if (event.reset) sendReset(event.reset.seed ?? state.welcome.seed);
    else if (event.ping) state.link.request((seq) => ping({ seq, time: performance.now() / 1000 }));
  }
  if (state.replay.done && state.inFlight.size === 0) {
    state.replay = null;
    element("record-status").textContent = "replay finished";
  }
}

// Sends a control; false when the link could not take it.
function sendControl(input) {
  const seq = state.link.request((seq) => control({ seq, time: performance.now() / 1000, ...input }));
  if (seq === null) return false;
  state.inFlight.add(seq);
  state.lastPing = performance.now();
  if (state.recorder) state.recorder.control(input);
  return true;
}

// -- the animation frame --------------------------------------------------------------------------

let previous = null;

function frame(now) {
  requestAnimationFrame(frame);
  state.ticks += 1;
  const seconds = previous === null ? 0 : Math.min((now - previous) / 1000, MAX_STEP_S);
  previous = now;
  if (seconds > 0) state.renderFps += (1 / seconds - state.renderFps) * 0.05;
  try {
    step(seconds, now);
  } catch (error) {
    // One bad frame must not stop the loop (the tab stays alive); the first error is kept.
    if (state.frameError === null) { state.frameError = String(error.stack || error); console.error(error); }
  }
}

function step(seconds, now) {
  const playback = state.playback;
  if (!playback) return;
  const lead = leadFrames(state.link.roundTripMs, playback.fps);
  if (state.link.ready && state.resetPending === null) {
    if (state.replay) replayStep(seconds);
    else {
      state.input = state.mapper.update(devices.read(), seconds, camera.forward);
      // a press of the new-ball key rides on the next control sent, once
      state.newBallWanted = state.newBallWanted || state.input.newBall;
      if (state.inFlight.size < MAX_CONTROLS_IN_FLIGHT) {
        const frames = playback.wanted(lead);
        if (frames > 0 && sendControl({ ...state.input, frames, new_ball: state.newBallWanted })) state.newBallWanted = false;
      }
    }
    if (now - state.lastPing > PING_EVERY_S * 1000) {
      state.lastPing = now;
      state.link.request((seq) => ping({ seq, time: now / 1000 }));
    }
  }
  playback.advance(seconds, lead);
  const pose = playback.sample();
  if (pose === null) return;
  state.pose = pose;
  state.positions = state.skeleton.positions(pose.root, pose.rotations);
  camera.update(pose.root, seconds);
  if (state.scene) state.scene.draw(pose, state.positions, state.lastFrames?.trajectory ?? null, camera.view);
  const rtt = state.link.roundTripMs;
  hud.update({
    "round trip": rtt === null ? "-" : `${rtt.toFixed(1)} ms`,
    "model": `${state.generation.model_ms.toFixed(1)} ms`,
    "server tick": `${state.timings.tick_ms.toFixed(1)} ms`,
    "batch": String(state.generation.batch),
    "lead": `${lead} frames`,
    "late frames": String(playback.lateFrames),
    "skill": pose.skill,
    "input": `${state.input.skill} ${state.input.intensity.toFixed(2)}`,
    "frame": String(Math.floor(pose.index)),
    "render": `${state.renderFps.toFixed(0)} fps`,
    "gamepad": devices.gamepadName ? "yes" : "none",
  });
}

function resize() {
  if (state.scene) state.scene.resize(window.innerWidth, window.innerHeight);
}

window.addEventListener("resize", resize);
element("debug").addEventListener("click", () => {
  if (!state.scene) return;
  state.scene.showDebug = !state.scene.showDebug;
  element("debug").setAttribute("aria-pressed", String(state.scene.showDebug));
});
element("reset").addEventListener("click", () => state.welcome && sendReset(state.welcome.seed));
element("record").addEventListener("click", () => {
  if (!state.welcome) return;
  if (state.recorder) stopRecording(true); else startRecording();
});
element("load").addEventListener("change", async (event) => {
  const file = event.target.files[0];
  if (file) startReplay(await file.text());
  event.target.value = "";
});
Object.assign(window.smgdiff, { startRecording, stopRecording, startReplay });
start();
