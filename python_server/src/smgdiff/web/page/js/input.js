// Keyboard and gamepad -> a control's direction, intensity and skill, camera-relative, with the
// same meaning as the Unity client's ControlMapper (unity_client/.../Control/ControlMapper.cs):
// keys answer at a tap intensity and ease up while held (Shift sprints), the stick has a radial
// deadzone and a response curve with the right trigger as sprint, and shoot, trick and celebrate
// are taps that play for a while. Running is dribble, or move with the ball left (off-ball
// toggle); no input is stand. So every one of the six skills has a key. B (a pad's right bumper)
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
  tapSeconds: { shoot: 1.2, trick: 1.0, celebrate: 2.5 },   // how long a tapped skill plays
};

export const KEYS = {
  forward: ["KeyW", "ArrowUp"], back: ["KeyS", "ArrowDown"], left: ["KeyA", "ArrowLeft"],
  right: ["KeyD", "ArrowRight"], sprint: ["ShiftLeft", "ShiftRight"],
  shoot: ["Space", "KeyJ"], trick: ["KeyK"], celebrate: ["KeyL"], offBall: ["KeyM"], newBall: ["KeyB"],
};

// The standard gamepad mapping (https://w3c.github.io/gamepad/#remapping).
export const PAD = { shoot: 0, offBall: 1, trick: 2, celebrate: 3, newBall: 5, sprintTrigger: 7 };

const TAPPED = ["shoot", "trick", "celebrate"];
const BUTTONS = [...TAPPED, "offBall", "newBall"];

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

// One device state: what the keys and the pad hold right now.
export function emptyDevice() {
  return { keys: { x: 0, y: 0 }, sprintKey: false, stick: { x: 0, y: 0 }, sprintTrigger: 0,
           shoot: false, trick: false, celebrate: false, offBall: false, newBall: false };
}

export class InputMapper {
  constructor(skills, mapping = MAPPING) {
    if (!skills || skills.length === 0) throw new Error("the server offered no skills; a control needs one");
    this.skills = new Set(skills);
    this.fallback = skills[0];
    this.mapping = mapping;
    this.previous = emptyDevice();
    this.keyHeldSeconds = 0;
    this.keyIntensity = 0;
    this.tapped = null;
    this.tappedSecondsLeft = 0;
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
    let pressed = false;
    for (const skill of TAPPED) {
      if (device[skill] && !this.previous[skill] && this.skills.has(skill)) {
        this.tapped = skill;
        this.tappedSecondsLeft = this.mapping.tapSeconds[skill];
        pressed = true;
      }
    }
    if (pressed || this.tapped === null || device[this.tapped]) return;
    this.tappedSecondsLeft -= dt;
    if (this.tappedSecondsLeft <= 0) this.tapped = null;
  }

  currentSkill(moving) {
    if (this.tapped !== null) return this.tapped;
    const locomotion = !moving ? "stand" : this.offBall ? "move" : "dribble";
    return this.skills.has(locomotion) ? locomotion : this.fallback;
  }
}

// The browser's devices -> a device state. Keyboard from key events on `target`; the first
// connected gamepad from the Gamepad API, read on every call (the API has no events for axes).
export class Devices {
  constructor(target = window, getGamepads = () => (navigator.getGamepads ? navigator.getGamepads() : [])) {
    this.held = new Set();
    this.getGamepads = getGamepads;
    this.gamepadName = null;
    const watched = new Set(Object.values(KEYS).flat());
    target.addEventListener("keydown", (event) => {
      if (event.target && ["INPUT", "SELECT", "TEXTAREA"].includes(event.target.tagName)) return;
      if (watched.has(event.code)) { this.held.add(event.code); event.preventDefault(); }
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
    for (const button of BUTTONS) device[button] = this.any(KEYS[button]);
    const pad = [...(this.getGamepads() || [])].find((gamepad) => gamepad && gamepad.connected);
    this.gamepadName = pad ? pad.id : null;
    if (pad) {
      const button = (index) => (pad.buttons[index] ? pad.buttons[index].value ?? (pad.buttons[index].pressed ? 1 : 0) : 0);
      device.stick = { x: pad.axes[0] || 0, y: -(pad.axes[1] || 0) };   // the pad's y points down
      device.sprintTrigger = button(PAD.sprintTrigger);
      for (const name of BUTTONS) device[name] = device[name] || button(PAD[name]) > 0.5;
    }
    return device;
  }
}
