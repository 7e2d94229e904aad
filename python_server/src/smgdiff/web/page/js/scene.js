// Drawing with three.js: the pitch, the ball, a body of capsules built from the skeleton that
// `welcome` describes, and (when asked) the trajectories and the contacts. The server's frame
// (right-handed, Y up, metres) is three.js's own, so positions go in unchanged.
import * as THREE from "three";

const PITCH = { length: 105, width: 68 };
// Capsule radius per bone, by the child joint's name; the torso is thicker than the limbs.
const RADIUS = { spine: 0.09, neck: 0.05, head: 0.1, collar: 0.05, hip: 0.08, knee: 0.065, ankle: 0.05,
                 foot: 0.04, shoulder: 0.05, elbow: 0.04, wrist: 0.035, hand: 0.03 };
const TRAJECTORY_COLORS = { wished: 0xffd54a, predicted: 0x4fc3f7, blended: 0xff5c8a };
// Contact channels (frames.contacts): foot-ground for l_ankle, r_ankle, l_foot, r_foot, then
// foot-ball for the left and right foot.
const CONTACT_JOINTS = ["l_ankle", "r_ankle", "l_foot", "r_foot"];

function radiusOf(name) {
  const key = Object.keys(RADIUS).find((part) => name.includes(part));
  return key ? RADIUS[key] : 0.05;
}

function pitchLines() {
  const half = { x: PITCH.width / 2, z: PITCH.length / 2 };
  const points = [];
  const segment = (ax, az, bx, bz) => points.push(new THREE.Vector3(ax, 0.01, az), new THREE.Vector3(bx, 0.01, bz));
  const rectangle = (x0, z0, x1, z1) => {
    segment(x0, z0, x1, z0); segment(x1, z0, x1, z1); segment(x1, z1, x0, z1); segment(x0, z1, x0, z0);
  };
  rectangle(-half.x, -half.z, half.x, half.z);
  segment(-half.x, 0, half.x, 0);
  for (const side of [-1, 1]) {
    rectangle(-20.16, side * half.z, 20.16, side * (half.z - 16.5));   // penalty areas
    rectangle(-9.16, side * half.z, 9.16, side * (half.z - 5.5));      // goal areas
  }
  const circle = 48;
  for (let i = 0; i < circle; i++) {
    const a = (i / circle) * 2 * Math.PI, b = ((i + 1) / circle) * 2 * Math.PI;
    segment(9.15 * Math.cos(a), 9.15 * Math.sin(a), 9.15 * Math.cos(b), 9.15 * Math.sin(b));
  }
  return new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(points),
                                new THREE.LineBasicMaterial({ color: 0xf4f8f0 }));
}

export class Scene {
  constructor(canvas, skeleton, ballRadius) {
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x9fc6e6);
    this.scene.fog = new THREE.Fog(0x9fc6e6, 40, 140);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.05, 400);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x4a6b3a, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(8, 20, 6);
    this.scene.add(sun);

    const grass = new THREE.Mesh(new THREE.PlaneGeometry(PITCH.width + 20, PITCH.length + 20),
                                 new THREE.MeshLambertMaterial({ color: 0x3f8f3a }));
    grass.rotation.x = -Math.PI / 2;
    this.scene.add(grass, pitchLines());

    this.skeleton = skeleton;
    this.bones = [];
    const bodyMaterial = new THREE.MeshStandardMaterial({ color: 0xd8462f, roughness: 0.6 });
    const limbMaterial = new THREE.MeshStandardMaterial({ color: 0xf0c8a0, roughness: 0.7 });
    skeleton.parents.forEach((parent, joint) => {
      if (parent < 0) return;
      const length = Math.hypot(...skeleton.offsets[joint]);
      if (length < 1e-3) return;
      const radius = radiusOf(skeleton.names[joint]);
      const torso = /spine|neck|collar|hip|pelvis/.test(skeleton.names[joint]);
      const mesh = new THREE.Mesh(new THREE.CapsuleGeometry(radius, Math.max(length - radius, 0.01), 4, 10),
                                  torso ? bodyMaterial : limbMaterial);
      this.scene.add(mesh);
      this.bones.push({ mesh, joint, parent });
    });
    this.head = new THREE.Mesh(new THREE.SphereGeometry(0.11, 16, 12), limbMaterial);
    this.scene.add(this.head);

    this.ball = new THREE.Mesh(new THREE.SphereGeometry(ballRadius, 24, 16),
                               new THREE.MeshStandardMaterial({ color: 0xffffff, roughness: 0.4 }));
    this.ballShadow = new THREE.Mesh(new THREE.CircleGeometry(ballRadius, 16),
                                     new THREE.MeshBasicMaterial({ color: 0x1d3d1a, transparent: true, opacity: 0.5 }));
    this.ballShadow.rotation.x = -Math.PI / 2;
    this.scene.add(this.ball, this.ballShadow);

    this.trajectories = {};
    for (const [name, color] of Object.entries(TRAJECTORY_COLORS)) {
      const line = new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color }));
      line.visible = false;
      this.trajectories[name] = line;
      this.scene.add(line);
    }
    this.contactMarkers = CONTACT_JOINTS.map(() => {
      const marker = new THREE.Mesh(new THREE.RingGeometry(0.05, 0.08, 20),
                                    new THREE.MeshBasicMaterial({ color: 0x00e0ff, side: THREE.DoubleSide }));
      marker.rotation.x = -Math.PI / 2;
      marker.visible = false;
      this.scene.add(marker);
      return marker;
    });
    this.showDebug = false;
    this.up = new THREE.Vector3(0, 1, 0);
  }

  // Where a world position is drawn on the canvas, in CSS pixels from its top left.
  screenPoint(position) {
    const projected = new THREE.Vector3(...position).project(this.camera);
    const canvas = this.renderer.domElement;
    return [(projected.x + 1) / 2 * canvas.clientWidth, (1 - projected.y) / 2 * canvas.clientHeight];
  }

  resize(width, height) {
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / Math.max(height, 1);
    this.camera.updateProjectionMatrix();
  }

  // `pose`: a Playback sample; `positions`: its world joint positions; `trajectory`: the newest
  // frames message's trajectories (or null).
  draw(pose, positions, trajectory, camera) {
    const joint = (j) => new THREE.Vector3(...positions[j]);
    for (const { mesh, joint: child, parent } of this.bones) {
      const a = joint(parent), b = joint(child);
      mesh.position.copy(a).add(b).multiplyScalar(0.5);
      mesh.quaternion.setFromUnitVectors(this.up, b.sub(a).normalize());
    }
    this.head.position.copy(joint(this.skeleton.names.indexOf("head"))).add(new THREE.Vector3(0, 0.06, 0));
    this.ball.position.set(...pose.ball);
    this.ballShadow.position.set(pose.ball[0], 0.012, pose.ball[2]);
    // A foot-ball contact lights the ball up.
    this.ball.material.color.setHex(this.showDebug && pose.contacts.slice(4).some((c) => c > 0.5) ? 0xffe14a : 0xffffff);

    for (const [name, line] of Object.entries(this.trajectories)) {
      line.visible = this.showDebug && trajectory !== null;
      if (!line.visible) continue;
      const rows = trajectory[name].data;
      const points = [];
      for (let i = 0; i < rows.length; i += 4) points.push(new THREE.Vector3(rows[i], 0.03, rows[i + 1]));
      line.geometry.setFromPoints(points);
    }
    CONTACT_JOINTS.forEach((name, i) => {
      const marker = this.contactMarkers[i];
      marker.visible = this.showDebug && pose.contacts[i] > 0.5;
      const at = positions[this.skeleton.names.indexOf(name)];
      marker.position.set(at[0], 0.015, at[2]);
    });

    this.camera.position.set(...camera.position);
    this.camera.lookAt(...camera.target);
    this.renderer.render(this.scene, this.camera);
  }
}
