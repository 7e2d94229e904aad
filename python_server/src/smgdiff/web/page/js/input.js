// Keyboard and gamepad -> a control's direction, intensity and skill, camera-relative, with the
// same meaning as the Unity client's ControlMapper (unity_client/.../Control/ControlMapper.cs):
// keys answer at a tap intensity and ease up while held (Shift sprints), the stick has a radial
// deadzone and a response curve with the right trigger as sprint. Which skill plays is the
// server's skill table (welcome.skill_table, PROTOCOL.md section 6): no input plays its idle
// skill, running its run on the ball or, after the off-ball toggle, its run off the ball, and
// each tapped skill has a button that plays it for the table's tap_seconds. So every skill the
// server offers has an input, a new one included (it gets a spare key). B (a pad's right bumper)
// asks for a new ball at the feet (protocol 1.2), once per press.

export const MAPPING = {
  keyTapIntensity: 0.45,      // a key's intensity at the moment it is pressed
  keyHeldIntensity: 0.75,     // where a held key eases to over keyRampSeconds
  keyRampSeconds: 0.8,
  sprintIntensity: 1.0,       // Shift (keyboard)
  keyIntensityHalflife: 0.1,  // seconds for the key intensity to cover half the way to its target
  stickInnerDeadzone: 0.15,   // stick magnitudes below this are no input
  stickOuterDeadzone: 0.95,   // and above this full press
  stickResponseExponent: 1.6, // intensity = pushed^exponent: fine control at small deflections
};

export const KEYS = {
  forward: ["KeyW", "ArrowUp"], back: ["KeyS", "ArrowDown"], left: ["KeyA", "ArrowLeft"],
  right: ["KeyD", "ArrowRight"], sprint: ["ShiftLeft", "ShiftRight"], offBall: ["KeyM"], newBall: ["KeyB"],
};
// The buttons of tapped skills, by skill name (a binding, as the Unity client's input actions);
// a tapped skill the page has no binding for gets the next spare key and pad button.
export const SKILL_KEYS = { shoot: ["Space", "KeyJ"], trick: ["KeyK"], celebrate: ["KeyL"] };
const SPARE_KEYS = ["KeyU", "KeyI", "KeyO", "KeyP", "KeyH", "KeyN"];

// The standard gamepad mapping (https://w3c.github.io/gamepad/#remapping).
export const PAD = { offBall: 1, newBall: 5, sprintTrigger: 7 };
export const SKILL_PAD = { shoot: 0, trick: 2, celebrate: 3 };
const SPARE_PAD = [4, 12, 13, 14, 15, 6];

// The session's skills: welcome.skill_table, or for a server without one (protocol 1.0, 1.1)
// the offered names with no input known, so every input plays the first of them.
export function skillTableOf(welcome) {
  if (Array.isArray(welcome.skill_table)) return welcome.skill_table;
  return (welcome.skills || []).map((name, index) => ({ name, index, display: name, on_ball: true, input: "unknown" }));
}

// {skill name: {keys, pad}} for every tapped skill of `table`: its own binding or a spare one.
export function skillButtons(table) {
  const buttons = {};
  let spare = 0;
  for (const skill of table.filter((entry) => entry.input === "tap")) {
    const own = SKILL_KEYS[skill.name] !== undefined;
    buttons[skill.name] = { keys: own ? SKILL_KEYS[skill.name] : [SPARE_KEYS[spare]].filter(Boolean),
                            pad: own ? SKILL_PAD[skill.name] : SPARE_PAD[spare] };
    if (!own) spare += 1;
  }
  return buttons;
}

// A direction on the screen (x right, y forward, as the camera sees it) on the server's ground
// (x, z). `cameraForward` is the camera's viewing direction projected on the ground, [x, z].
// The server frame is right-handed with Y up, so the camera's right is forward x up = (-fz, fx).
export function serverDirection(screen, cameraForward) {
  const length = Math.hypot(cameraForward[0], cameraForward[1]) || 1;
  const fx = cameraForward[0] / length, fz = cameraForward[1] / length;
  return [screen.x * -fz + screen.y * fx, screen.x * fx + screen.y * fz];
}

const clamp01 = (value) => Math.min(1, Math.max(0, value));
const smoothstep = (t) => { const x = clamp01(t); return x * x * (3 - 2 * x); };
const halflifeBlend = (dt, halflife) => (halflife > 0 ? 1 - 2 ** (-dt / halflife) : 1);

const PAD_NAMES = { 0: "A", 1: "B", 2: "X", 3: "Y", 4: "LB", 5: "RB", 6: "LT", 12: "d-pad up", 13: "d-pad down",
                    14: "d-pad left", 15: "d-pad right" };
const keyName = (code) => code.replace(/^Key/, "");

// What each input plays, as [[keys, what], ...] pairs for the keyboard and a line for the pad:
// the page's help, written from the session's table and buttons.
export function inputHelp(table, buttons) {
  const named = (input, onBall) => table.find((skill) => skill.input === input && (onBall === undefined || skill.on_ball === onBall));
  const onBall = named("run", true), offBall = named("run", false), idle = named("idle");
  const keys = [["WASD / arrows", `${onBall ? onBall.display : "run"} (camera-relative)`], ["Shift", "sprint"]];
  const pad = ["left stick", "right trigger sprint"];
  for (const [name, button] of Object.entries(buttons)) {
    const display = table.find((skill) => skill.name === name).display;
    if (button.keys.length) keys.push([button.keys.map(keyName).join(" / "), display]);
    if (button.pad !== undefined) pad.push(`${PAD_NAMES[button.pad]} ${display}`);
  }
  if (offBall) {
    keys.push([KEYS.offBall.map(keyName).join(" / "), `off the ball: ${offBall.display}`]);
    pad.push(`${PAD_NAMES[PAD.offBall]} off the ball`);
  }
  keys.push([KEYS.newBall.map(keyName).join(" / "), "a new ball at the feet"]);
  pad.push(`${PAD_NAMES[PAD.newBall]} a new ball`);
  if (idle) keys.push(["no key", idle.display]);
  return { keys, pad: pad.join(", ") };
}

// One device state: what the keys and the pad hold right now (`skills`: skill name -> its button held).
export function emptyDevice() {
  return { keys: { x: 0, y: 0 }, sprintKey: false, stick: { x: 0, y: 0 }, sprintTrigger: 0, skills: {}, offBall: false,
           newBall: false };
}

export class InputMapper {
  // `table`: the session's skills (skillTableOf(welcome)).
  constructor(table, mapping = MAPPING) {
    if (!table || table.length === 0) throw new Error("the server offered no skills; a control needs one");
    this.tapped = table.filter((skill) => skill.input === "tap");
    const find = (input, onBall) => table.find((skill) => skill.input === input && (onBall === undefined || skill.on_ball === onBall));
    this.idle = find("idle");
    this.runs = { onBall: find("run", true), offBall: find("run", false) };
    this.fallback = table[0].name;
    this.mapping = mapping;
    this.previous = emptyDevice();
    this.keyHeldSeconds = 0;
    this.keyIntensity = 0;
    this.playing = null;        // the tapped skill playing, or null
    this.playingSecondsLeft = 0;
    this.offBall = false;
  }

  // The control for this rendered frame: {direction: [x, z], intensity, skill, newBall}; newBall
  // is true on the frame the button goes down.
  update(device, dt, cameraForward) {
    this.updateSkillButtons(device, dt);
    const newBall = device.newBall && !this.previous.newBall;
    let screen, intensity;
    const keyLength = Math.hypot(device.keys.x, device.keys.y);
    if (keyLength > 0) {
      screen = { x: device.keys.x / keyLength, y: device.keys.y / keyLength };
      intensity = this.keyboardIntensity(device.sprintKey, dt);
    } else {
      this.keyHeldSeconds = 0;
      this.keyIntensity = 0;
      intensity = this.stickIntensity(device.stick, device.sprintTrigger);
      const stickLength = Math.hypot(device.stick.x, device.stick.y);
      screen = intensity > 0 ? { x: device.stick.x / stickLength, y: device.stick.y / stickLength } : { x: 0, y: 0 };
    }
    this.previous = { ...device };
    return {
      direction: intensity > 0 ? serverDirection(screen, cameraForward) : [0, 0],
      intensity,
      skill: this.currentSkill(intensity > 0),
      newBall,
    };
  }

  keyboardIntensity(sprint, dt) {
    const m = this.mapping;
    const justPressed = this.keyHeldSeconds === 0;
    this.keyHeldSeconds += dt;
    const ramp = smoothstep(m.keyRampSeconds > 0 ? this.keyHeldSeconds / m.keyRampSeconds : 1);
    const target = sprint ? m.sprintIntensity : m.keyTapIntensity + (m.keyHeldIntensity - m.keyTapIntensity) * ramp;
    // A press answers at once with the tap intensity and eases from there, so neither holding
    // on nor pressing Shift makes the intensity jump.
    if (justPressed) this.keyIntensity = m.keyTapIntensity;
    this.keyIntensity += (target - this.keyIntensity) * halflifeBlend(dt, m.keyIntensityHalflife);
    return clamp01(this.keyIntensity);
  }

  stickIntensity(stick, sprintTrigger) {
    const m = this.mapping;
    const magnitude = Math.hypot(stick.x, stick.y);
    const span = m.stickOuterDeadzone - m.stickInnerDeadzone;
    if (magnitude <= m.stickInnerDeadzone || span <= 0) return 0;
    // Radial deadzone: diagonals are as sensitive as the axes, and the intensity starts at 0 at
    // the deadzone's edge instead of jumping.
    const pushed = clamp01((magnitude - m.stickInnerDeadzone) / span);
    const intensity = pushed ** m.stickResponseExponent;
    return intensity + (1 - intensity) * clamp01(sprintTrigger);
  }

  updateSkillButtons(device, dt) {
    if (device.offBall && !this.previous.offBall) this.offBall = !this.offBall;
    const held = (state, skill) => Boolean(state.skills && state.skills[skill.name]);
    let pressed = false;
    for (const skill of this.tapped) {   // of two presses on one frame, the later skill in the table
      if (held(device, skill) && !held(this.previous, skill)) {
        this.playing = skill;
        this.playingSecondsLeft = skill.tap_seconds;
        pressed = true;
      }
    }
    if (pressed || this.playing === null || held(device, this.playing)) return;
    this.playingSecondsLeft -= dt;
    if (this.playingSecondsLeft <= 0) this.playing = null;
  }

  currentSkill(moving) {
    if (this.playing !== null) return this.playing.name;
    const locomotion = !moving ? this.idle : this.offBall ? this.runs.offBall : this.runs.onBall;
    return locomotion ? locomotion.name : this.fallback;
  }
}

// The browser's devices -> a device state. Keyboard from key events on `target`; the first
// connected gamepad from the Gamepad API, read on every call (the API has no events for axes).
export class Devices {
  constructor(target = window, getGamepads = () => (navigator.getGamepads ? navigator.getGamepads() : [])) {
    this.held = new Set();
    this.getGamepads = getGamepads;
    this.gamepadName = null;
    this.buttons = {};   // skillButtons(table) of the session
    target.addEventListener("keydown", (event) => {
      if (event.target && ["INPUT", "SELECT", "TEXTAREA"].includes(event.target.tagName)) return;
      const watched = Object.values(KEYS).flat().concat(...Object.values(this.buttons).map((button) => button.keys));
      if (watched.includes(event.code)) { this.held.add(event.code); event.preventDefault(); }
    });
    target.addEventListener("keyup", (event) => this.held.delete(event.code));
    target.addEventListener("blur", () => this.held.clear());   // a key released in another window
  }

  any(names) { return names.some((code) => this.held.has(code)); }

  read() {
    const device = emptyDevice();
    device.keys.x = (this.any(KEYS.right) ? 1 : 0) - (this.any(KEYS.left) ? 1 : 0);
    device.keys.y = (this.any(KEYS.forward) ? 1 : 0) - (this.any(KEYS.back) ? 1 : 0);
    device.sprintKey = this.any(KEYS.sprint);
    device.offBall = this.any(KEYS.offBall);
    device.newBall = this.any(KEYS.newBall);
    for (const [skill, button] of Object.entries(this.buttons)) device.skills[skill] = this.any(button.keys);
    const pad = [...(this.getGamepads() || [])].find((gamepad) => gamepad && gamepad.connected);
    this.gamepadName = pad ? pad.id : null;
    if (pad) {
      const button = (index) => (pad.buttons[index] ? pad.buttons[index].value ?? (pad.buttons[index].pressed ? 1 : 0) : 0);
      device.stick = { x: pad.axes[0] || 0, y: -(pad.axes[1] || 0) };   // the pad's y points down
      device.sprintTrigger = button(PAD.sprintTrigger);
      device.offBall = device.offBall || button(PAD.offBall) > 0.5;
      device.newBall = device.newBall || button(PAD.newBall) > 0.5;
      for (const [skill, { pad: index }] of Object.entries(this.buttons)) {
        if (index !== undefined) device.skills[skill] = device.skills[skill] || button(index) > 0.5;
      }
    }
    return device;
  }
}
