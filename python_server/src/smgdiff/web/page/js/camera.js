// A follow camera the mouse orbits: it keeps behind and above a target that eases after the
// player; dragging turns it (yaw) and tilts it (pitch), the wheel moves it in and out. Its view
// direction on the ground is what the input makes camera-relative.

const TAU = 2 * Math.PI;

export class FollowCamera {
  constructor({ yaw = 0, pitch = 0.35, distance = 6, height = 1.0, follow = 0.15 } = {}) {
    this.yaw = yaw;             // radians about +Y; 0 looks along +Z (the player's start heading)
    this.pitch = pitch;         // radians above the horizon
    this.distance = distance;   // metres from the target
    this.height = height;       // target height above the root's ground point
    this.follow = follow;       // seconds for the target to cover half the way to the player
    this.target = null;
  }

  // Mouse: drag to orbit, wheel to zoom. Returns a function that removes the listeners.
  attach(element) {
    let dragging = null;
    const down = (event) => {
      dragging = { x: event.clientX, y: event.clientY };
      element.setPointerCapture?.(event.pointerId);
    };
    const move = (event) => {
      if (!dragging) return;
      this.orbit((event.clientX - dragging.x) * -0.005, (event.clientY - dragging.y) * 0.005);
      dragging = { x: event.clientX, y: event.clientY };
    };
    const up = () => { dragging = null; };
    const wheel = (event) => { event.preventDefault(); this.zoom(Math.exp(event.deltaY * 0.001)); };
    element.addEventListener("pointerdown", down);
    element.addEventListener("pointermove", move);
    element.addEventListener("pointerup", up);
    element.addEventListener("wheel", wheel, { passive: false });
    return () => {
      element.removeEventListener("pointerdown", down);
      element.removeEventListener("pointermove", move);
      element.removeEventListener("pointerup", up);
      element.removeEventListener("wheel", wheel);
    };
  }

  orbit(yawBy, pitchBy) {
    this.yaw = (this.yaw + yawBy) % TAU;
    this.pitch = Math.min(1.4, Math.max(0.05, this.pitch + pitchBy));
  }

  zoom(factor) { this.distance = Math.min(40, Math.max(1.5, this.distance * factor)); }

  // Eases the target towards the player's root (frame-rate independent).
  update(root, seconds) {
    const goal = [root[0], this.height, root[2]];
    if (this.target === null) { this.target = goal; return; }
    const share = 1 - 2 ** (-seconds / this.follow);
    this.target = this.target.map((value, i) => value + (goal[i] - value) * share);
  }

  // The camera's view direction on the ground, [x, z].
  get forward() { return [Math.sin(this.yaw), Math.cos(this.yaw)]; }

  get position() {
    const [fx, fz] = this.forward, flat = Math.cos(this.pitch) * this.distance;
    const target = this.target || [0, this.height, 0];
    return [target[0] - fx * flat, target[1] + Math.sin(this.pitch) * this.distance, target[2] - fz * flat];
  }

  get view() { return { position: this.position, target: this.target || [0, this.height, 0] }; }
}
