// Checks of the web client's modules, run inside the page in headless Chromium by
// tests/test_web_client.py (which evaluates this file and calls one of CHECKS with its
// arguments). Each returns plain data that the Python test asserts on.

const CHECKS = {
  // Every vector: decode(msgpack_hex) equals the message, and encode(message) gives the bytes
  // back exactly. `tagged` is the message with floats as {"$f64": x} and bin as {"$bin": hex}.
  async vectors(vectors) {
    const { decode, encode, f64 } = await import("/js/msgpack.js");
    const hex = (bytes) => Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
    const fromHex = (text) => new Uint8Array((text.match(/../g) || []).map((pair) => parseInt(pair, 16)));
    const untag = (value, floats) => {
      if (Array.isArray(value)) return value.map((item) => untag(item, floats));
      if (value === null || typeof value !== "object") return value;
      if ("$f64" in value) return floats ? f64(value.$f64) : value.$f64;
      if ("$bin" in value) return fromHex(value.$bin);
      return Object.fromEntries(Object.entries(value).map(([key, item]) => [key, untag(item, floats)]));
    };
    const same = (a, b) => {
      if (a instanceof Uint8Array || b instanceof Uint8Array) return a instanceof Uint8Array && b instanceof Uint8Array && hex(a) === hex(b);
      if (Array.isArray(a)) return Array.isArray(b) && a.length === b.length && a.every((item, i) => same(item, b[i]));
      if (a !== null && typeof a === "object") {
        return b !== null && typeof b === "object" && JSON.stringify(Object.keys(a)) === JSON.stringify(Object.keys(b)) &&
          Object.keys(a).every((key) => same(a[key], b[key]));
      }
      return Object.is(a, b);
    };
    return vectors.map(({ name, tagged, msgpack_hex }) => ({
      name,
      decoded: same(decode(fromHex(msgpack_hex)), untag(tagged, false)),
      encoded: hex(encode(untag(tagged, true))) === msgpack_hex,
    }));
  },

  // The page's message builders, from each vector's logical fields, give the vector's bytes.
  async builders(vectors) {
    const protocol = await import("/js/protocol.js");
    const hex = (bytes) => Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
    const built = {
      "hello": protocol.hello, "hello-minimal": protocol.hello, "control": protocol.control,
      "control-new_ball": protocol.control,
      "config": protocol.config, "reset": protocol.reset, "ping": protocol.ping, "bye": protocol.bye,
    };
    return vectors.map(({ name, message, msgpack_hex }) => (
      { name, encoded: hex(protocol.encodeMessage(built[name](message))) === msgpack_hex }));
  },

  // Playback on made-up frames: a root walking +Z at 3 m/s with a 0.3 m jump at the seam of
  // frame 20, fed in chunks; sampled at two browser frame rates.
  async playback() {
    const { Playback, remainingShare } = await import("/js/playback.js");
    const fps = 30, jump = 0.3, seam = 20;
    const rawZ = (i) => 3 * i / fps + (i >= seam ? jump : 0);
    const message = (start, count) => {
      const floats = (width, fill) => ({ shape: [count, width], data: new Float32Array(count * width).map((_, k) => fill(Math.floor(k / width), k % width)) });
      return {
        type: "frames", start_frame: start, count, skill: "dribble", seams: start <= seam && seam < start + count ? [seam - start] : [],
        root: floats(3, (i, axis) => (axis === 2 ? rawZ(start + i) : axis === 1 ? 0.9 : 0)),
        rotations: { shape: [count, 24, 4], data: new Float32Array(count * 96).map((_, k) => (k % 4 === 0 ? 1 : 0)) },
        ball: floats(3, (i, axis) => (axis === 2 ? rawZ(start + i) + 0.3 : axis === 1 ? 0.11 : 0)),
        ball_control: { shape: [count], data: new Float32Array(count).fill(1) },
        contacts: floats(6, () => 0),
      };
    };
    const run = (renderFps) => {
      const playback = new Playback(fps, { halflife: 0.1 });
      const shown = [];
      playback.push(message(0, 15));
      playback.push(message(15, 45));
      for (let k = 0; k < renderFps * 1.5; k++) {
        playback.advance(1 / renderFps, 3);
        shown.push([playback.playhead, playback.sample().root[2]]);
      }
      return { playback, shown };
    };
    const slow = run(60), fast = run(144);
    const at = (shown, frame) => shown.find(([playhead]) => playhead >= frame - 1e-6)[1];
    // The largest step between two consecutive render frames at 144 fps, around the seam and elsewhere.
    const steps = fast.shown.slice(1).map(([, z], i) => z - fast.shown[i][1]);
    const half = new Playback(fps);
    half.push(message(0, 3));
    half.advance(1.5 / fps, 1);
    // Late: ask for 10 frames, deliver 5, advance past them.
    const late = new Playback(fps);
    const wanted = late.wanted(10);
    late.push(message(0, 5));
    late.advance(0.5, 3);
    late.advance(0.1, 3);
    return {
      playheadAfter1s: [slow.shown[59][0], fast.shown[143][0]],
      maxStep: Math.max(...steps), normalStep: 3 / fps / (144 / fps),
      atSeam: at(fast.shown, seam), rawAtSeam: rawZ(seam), beforeSeam: rawZ(seam - 1),
      halfSecondAfter: at(fast.shown, seam + 15), rawHalfSecondAfter: rawZ(seam + 15),
      halfFrame: half.sample().root[2], halfFrameExpected: 1.5 * 3 / fps,
      share: [remainingShare(0, 0.1), remainingShare(0.1, 0.1)],
      wanted, lateFrames: late.lateFrames, lateHeld: late.playhead,
    };
  },

  // The skeleton's forward kinematics against the joints the server computed for the same frame.
  async kinematics() {
    const { Skeleton, framesOf } = await import("/js/playback.js");
    const { state } = window.smgdiff;
    const skeleton = new Skeleton(state.welcome);
    const message = state.lastFrames;
    const frame = framesOf(message)[0];
    const positions = skeleton.positions(frame.root, frame.rotations);
    let worst = 0;
    positions.forEach((position, j) => position.forEach((value, axis) => {
      worst = Math.max(worst, Math.abs(value - message.joints.data[j * 3 + axis]));
    }));
    return { worst, joints: positions.length };
  },

  // Camera-relative input: forward on the keys or stick goes where the camera looks.
  async mapping() {
    const { InputMapper, emptyDevice, inputHelp, serverDirection, skillButtons, skillTableOf } = await import("/js/input.js");
    const table = skillTableOf(window.smgdiff.state.welcome);
    const run = (change, seconds = 0.5, cameraForward = [0, 1], skills = table) => {
      const mapper = new InputMapper(skills);
      let control;
      for (let t = 0; t < seconds; t += 1 / 60) control = mapper.update({ ...emptyDevice(), ...change(t) }, 1 / 60, cameraForward);
      return control;
    };
    return {
      forwardLookingZ: run(() => ({ keys: { x: 0, y: 1 } })).direction,
      forwardLookingX: run(() => ({ keys: { x: 0, y: 1 } }), 0.5, [1, 0]).direction,
      rightLookingZ: serverDirection({ x: 1, y: 0 }, [0, 1]),
      tapIntensity: run(() => ({ keys: { x: 0, y: 1 } }), 1 / 60).intensity,
      heldIntensity: run(() => ({ keys: { x: 0, y: 1 } }), 2).intensity,
      sprint: run(() => ({ keys: { x: 0, y: 1 }, sprintKey: true }), 1).intensity,
      stickInDeadzone: run(() => ({ stick: { x: 0.1, y: 0 } })).intensity,
      stickFull: run(() => ({ stick: { x: 0, y: 1 } })).intensity,
      stickHalf: run(() => ({ stick: { x: 0, y: 0.55 } })).intensity,
      idle: run(() => ({})).skill,
      running: run(() => ({ keys: { x: 1, y: 0 } })).skill,
      shootTap: run((t) => ({ keys: { x: 0, y: 1 }, skills: { shoot: t < 0.1 } }), 0.5).skill,
      shootOver: run((t) => ({ keys: { x: 0, y: 1 }, skills: { shoot: t < 0.1 } }), 2).skill,
      offBall: run((t) => ({ keys: { x: 0, y: 1 }, offBall: t < 0.1 })).skill,
      // Each tapped skill plays for its table's seconds (counted at 60 Hz), then running resumes.
      tapFrames: Object.fromEntries(table.filter((skill) => skill.input === "tap").map((skill) => {
        const mapper = new InputMapper(table);
        let frames = 0;
        for (let t = 0; t < 10; t += 1 / 60) {
          const control = mapper.update({ ...emptyDevice(), keys: { x: 0, y: 1 }, skills: { [skill.name]: t < 1 / 120 } }, 1 / 60, [0, 1]);
          if (control.skill === skill.name) frames += 1;
        }
        return [skill.name, frames];
      })),
      // A skill the page has never heard of: a spare key plays it.
      added: (() => {
        const added = [...table, { name: "header", index: table.length, display: "Header", on_ball: true, input: "tap", tap_seconds: 0.5 }];
        const buttons = skillButtons(added);
        return { keys: buttons.header.keys, skill: run(() => ({ skills: { header: true } }), 0.1, [0, 1], added).skill,
                 help: inputHelp(added, buttons).keys.map((pair) => pair.join(" ")) };
      })(),
      help: inputHelp(table, skillButtons(table)),
    };
  },

  // The new-ball key: one request per press, and a frame that shows a new ball is played where
  // the ball lies (no inertialization or interpolation from the old ball, which a seam would give).
  async newBall() {
    const { InputMapper, emptyDevice, skillTableOf } = await import("/js/input.js");
    const { Playback } = await import("/js/playback.js");
    const mapper = new InputMapper(skillTableOf(window.smgdiff.state.welcome));
    const presses = [];
    for (const held of [true, true, true, false, true, true]) presses.push(mapper.update({ ...emptyDevice(), newBall: held }, 1 / 60, [0, 1]).newBall);
    const fps = 30, seam = 10;
    const message = (newBalls) => {
      const floats = (width, fill) => ({ shape: [30, width], data: new Float32Array(30 * width).map((_, k) => fill(Math.floor(k / width), k % width)) });
      return {
        type: "frames", start_frame: 0, count: 30, skill: "dribble", seams: [0, seam], new_balls: newBalls,
        root: floats(3, (i, axis) => (axis === 2 ? 0.1 * i : axis === 1 ? 0.9 : 0)),
        rotations: { shape: [30, 24, 4], data: new Float32Array(30 * 96).map((_, k) => (k % 4 === 0 ? 1 : 0)) },
        // the old ball rolls away far ahead; from the seam on a ball lies at the feet
        ball: floats(3, (i, axis) => (axis === 2 ? (i < seam ? 20 + 0.3 * i : 0.1 * seam + 0.57) : axis === 1 ? 0.11 : 0)),
        ball_control: { shape: [30], data: new Float32Array(30).map((_, i) => (i < seam ? 0 : 0.7)) },
        contacts: floats(6, () => 0),
      };
    };
    const shownBall = (newBalls, at) => {
      const playback = new Playback(fps, { halflife: 0.1 });
      playback.push(message(newBalls));
      const seen = [];
      for (let k = 0; k < 2 * at; k++) {
        playback.advance(1 / (2 * fps), 3);
        seen.push([playback.playhead, playback.sample().ball[2]]);
      }
      return seen;
    };
    const near = (seen, frame) => seen.find(([playhead]) => playhead >= frame - 1e-6)[1];
    const withFlag = shownBall([seam], seam + 3), withoutFlag = shownBall(undefined, seam + 3);
    return {
      presses,
      atNewBall: near(withFlag, seam), halfBefore: near(withFlag, seam - 0.5), oldBallBefore: 20 + 0.3 * (seam - 1),
      lies: 0.1 * seam + 0.57, atSeamWithoutFlag: near(withoutFlag, seam),
    };
  },
};
