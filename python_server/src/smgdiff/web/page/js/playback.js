// Playing the server's frames at its fps, whatever the browser's frame rate: frames are
// inertialized at seams as they arrive (as the Unity client's Inertializer does), buffered by
// frame number, and sampled at a fractional playhead between two frames. The lead (how many
// frames are asked for ahead of the playhead) follows the measured round trip.
// Quaternions are [w, x, y, z] as on the wire; everything is in the server's frame (Y up).

// -- quaternions and the skeleton ---------------------------------------------------------------

export function quatMultiply(a, b) {
  const [aw, ax, ay, az] = a, [bw, bx, by, bz] = b;
  return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
          aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw];
}

const conjugate = ([w, x, y, z]) => [w, -x, -y, -z];

function normalize(q) {
  const length = Math.hypot(...q) || 1;
  return q.map((value) => value / length);
}

export function rotate(q, v) {
  const [w, x, y, z] = q;
  // v + 2 w (q x v) + 2 q x (q x v), with q the vector part
  const cx = y * v[2] - z * v[1], cy = z * v[0] - x * v[2], cz = x * v[1] - y * v[0];
  return [v[0] + 2 * (w * cx + y * cz - z * cy), v[1] + 2 * (w * cy + z * cx - x * cz),
          v[2] + 2 * (w * cz + x * cy - y * cx)];
}

// Shortest-path normalized lerp: at 30 fps neighbouring frames are close, where nlerp and slerp agree.
export function nlerp(a, b, t) {
  const sign = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0 ? -1 : 1;
  return normalize(a.map((value, i) => value + (sign * b[i] - value) * t));
}

function toScaledAxis(q) {
  const [w, x, y, z] = w0(q);
  const sine = Math.hypot(x, y, z);
  if (sine < 1e-9) return [2 * x, 2 * y, 2 * z];
  const angle = 2 * Math.atan2(sine, w);
  return [x / sine * angle, y / sine * angle, z / sine * angle];
}

const w0 = (q) => (q[0] < 0 ? q.map((value) => -value) : q);   // the same rotation, w >= 0

function fromScaledAxis(v) {
  const angle = Math.hypot(...v);
  if (angle < 1e-9) return normalize([1, v[0] / 2, v[1] / 2, v[2] / 2]);
  const s = Math.sin(angle / 2) / angle;
  return [Math.cos(angle / 2), v[0] * s, v[1] * s, v[2] * s];
}

// The skeleton `welcome` describes: joint names, parents (-1 for the root) and rest offsets.
export class Skeleton {
  constructor(welcome) {
    this.names = welcome.joint_names;
    this.parents = welcome.parents;
    const offsets = welcome.rest_offsets.data;
    this.offsets = this.names.map((_, j) => [offsets[3 * j], offsets[3 * j + 1], offsets[3 * j + 2]]);
    this.parents.forEach((parent, j) => {
      if (parent >= j) throw new Error(`joint ${j}'s parent ${parent} does not come before it`);
    });
  }

  get count() { return this.names.length; }

  // World joint positions from the root position and the joint rotations (the pelvis's world
  // rotation, every other joint's relative to its parent): PROTOCOL.md section 4.
  positions(root, rotations) {
    const world = [], positions = [];
    for (let j = 0; j < this.count; j++) {
      const parent = this.parents[j];
      if (parent < 0) {
        world.push(rotations[j]);
        positions.push([...root]);
      } else {
        world.push(quatMultiply(world[parent], rotations[j]));
        const offset = rotate(world[parent], this.offsets[j]);
        positions.push(positions[parent].map((value, axis) => value + offset[axis]));
      }
    }
    return positions;
  }
}

// -- frames -----------------------------------------------------------------------------------

// One `frames` message -> one record per frame.
export function framesOf(message) {
  const records = [];
  const joints = message.rotations.shape[1];
  const seams = new Set(message.seams);
  const newBalls = new Set(message.new_balls || []);   // frames that show a new ball (protocol 1.2)
  for (let i = 0; i < message.count; i++) {
    const row = (array, width) => Array.from(array.data.subarray(i * width, (i + 1) * width));
    const rotations = [];
    for (let j = 0; j < joints; j++) {
      const at = (i * joints + j) * 4;
      rotations.push(Array.from(message.rotations.data.subarray(at, at + 4)));
    }
    records.push({
      index: message.start_frame + i, seam: seams.has(i), newBall: newBalls.has(i), skill: message.skill,
      root: row(message.root, 3), rotations, ball: row(message.ball, 3),
      ballControl: message.ball_control.data[i], contacts: row(message.contacts, 6),
    });
  }
  return records;
}

// -- inertialization ----------------------------------------------------------------------------

const HALVING_RATE = 1.6783469900166608;   // (1 + u) e^-u = 1/2 at this u
const NEGLIGIBLE_SHARE = 1e-4;

// The share of a seam's offset left `seconds` after it: a critically damped spring released at
// rest, halved after `halflife` seconds.
export function remainingShare(seconds, halflife) {
  if (halflife <= 0) return 0;
  const u = HALVING_RATE * seconds / halflife;
  return (1 + u) * Math.exp(-u);
}

const extrapolate = (beforeLast, last) => last.map((value, i) => 2 * value - beforeLast[i]);

// At a seam the old motion is carried on one frame (extrapolated from the two frames before);
// the difference to the new frame is an offset on the root, the ball and each joint rotation
// that decays to zero. Frames go through in arrival order, so the result depends on the frames
// alone, never on the render rate.
export class Inertializer {
  constructor(fps, halflife = 0.1) {
    this.fps = fps;
    this.halflife = halflife;
    this.reset();
  }

  reset() { this.last = null; this.beforeLast = null; this.offset = null; }

  process(frame) {
    if (this.last !== null && frame.index !== this.last.index + 1) this.reset();
    if (frame.seam && this.beforeLast !== null && this.halflife > 0) this.start(frame);
    const shown = this.offset ? this.apply(frame) : frame;
    this.beforeLast = this.last;
    this.last = shown;
    return shown;
  }

  start(frame) {
    const rotations = frame.rotations.map((rotation, j) => {
      const last = this.last.rotations[j];
      const step = quatMultiply(last, conjugate(this.beforeLast.rotations[j]));
      const ghost = normalize(quatMultiply(step, last));
      return toScaledAxis(quatMultiply(ghost, conjugate(rotation)));
    });
    this.offset = {
      seam: frame.index, rotations,
      root: extrapolate(this.beforeLast.root, this.last.root).map((value, i) => value - frame.root[i]),
      // a new ball is shown where it lies, not blended from the old one
      ball: frame.newBall ? [0, 0, 0] : extrapolate(this.beforeLast.ball, this.last.ball).map((value, i) => value - frame.ball[i]),
    };
  }

  apply(frame) {
    const share = remainingShare((frame.index - this.offset.seam) / this.fps, this.halflife);
    const shifted = (values, offset) => values.map((value, i) => value + offset[i] * share);
    const shown = {
      ...frame,
      root: shifted(frame.root, this.offset.root), ball: shifted(frame.ball, this.offset.ball),
      rotations: frame.rotations.map((rotation, j) => normalize(quatMultiply(
        fromScaledAxis(this.offset.rotations[j].map((value) => value * share)), rotation))),
    };
    if (share < NEGLIGIBLE_SHARE) this.offset = null;
    return shown;
  }
}

// -- the playback clock ---------------------------------------------------------------------------

const KEEP_BEHIND = 90;   // frames kept behind the playhead (trails, a late look back)

// How many frames to keep asked for ahead of the playhead: the round trip in frames, plus two for
// the jitter of the browser's and the server's ticks, within [3, 30].
export function leadFrames(roundTripMs, fps) {
  if (roundTripMs === null || roundTripMs === undefined) return 4;
  return Math.max(3, Math.min(30, Math.ceil(roundTripMs / 1000 * fps) + 2));
}

export class Playback {
  constructor(fps, { halflife = 0.1 } = {}) {
    this.fps = fps;
    this.inertializer = new Inertializer(fps, halflife);
    this.reset();
  }

  // A new session, or a reset: frame 0 comes next.
  reset() {
    this.frames = new Map();
    this.inertializer.reset();
    this.playhead = 0;          // in frames; frame i is shown exactly at playhead i
    this.requested = 0;         // frames asked for so far (the next control's first frame)
    this.newest = -1;           // the newest frame that arrived
    this.lateFrames = 0;        // times the playhead had to wait for a frame
    this.waitingFor = null;
    this.started = false;
  }

  // Frames to ask for now to stay `lead` frames ahead (0: enough are on their way).
  wanted(lead) {
    const count = Math.min(45, Math.floor(this.playhead) + lead + 1 - this.requested);
    if (count <= 0) return 0;
    this.requested += count;
    return count;
  }

  push(message) {
    for (const frame of framesOf(message)) {
      const shown = this.inertializer.process(frame);
      this.frames.set(shown.index, shown);
      this.newest = Math.max(this.newest, shown.index);
    }
  }

  // Moves the playhead on by `seconds`, as far as frames have arrived. Playback starts once
  // `lead` frames are in, so the first frames do not stutter.
  advance(seconds, lead = 1) {
    if (!this.started) {
      if (this.newest + 1 < Math.min(lead, 3)) return;
      this.started = true;
    }
    const target = this.playhead + seconds * this.fps;
    if (target <= this.newest) {
      this.playhead = target;
      this.waitingFor = null;
    } else {
      this.playhead = Math.max(this.playhead, this.newest);
      if (this.waitingFor !== this.newest + 1) {
        this.waitingFor = this.newest + 1;
        this.lateFrames += 1;
      }
    }
    for (const index of this.frames.keys()) if (index < this.playhead - KEEP_BEHIND) this.frames.delete(index);
  }

  // The pose at the playhead: root, rotations, ball interpolated between its two frames; the
  // nearer frame's skill, contacts and ball control. Null before the first frame.
  sample() {
    const index = Math.floor(this.playhead);
    const a = this.frames.get(index);
    if (!a) return null;
    const b = this.frames.get(index + 1) || a;
    const t = this.playhead - index;
    const lerp = (p, q) => p.map((value, i) => value + (q[i] - value) * t);
    const near = t < 0.5 ? a : b;
    return {
      index: this.playhead, skill: near.skill, contacts: near.contacts, ballControl: near.ballControl,
      // a new ball appears at b: the old one shows until then, never one gliding between them
      root: lerp(a.root, b.root), ball: b.newBall ? a.ball : lerp(a.ball, b.ball),
      rotations: a.rotations.map((rotation, j) => nlerp(rotation, b.rotations[j], t)),
    };
  }

  // Recent frames up to the playhead (oldest first), for drawing the path behind the player.
  history(count) {
    const frames = [];
    for (let index = Math.max(0, Math.floor(this.playhead) - count + 1); index <= this.playhead; index++) {
      const frame = this.frames.get(index);
      if (frame) frames.push(frame);
    }
    return frames;
  }
}
