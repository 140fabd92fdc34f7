// The Fetch view in 3D (three.js): the arm's links as the model's own primitives (boxes and
// capsules, posed per stored state by the server with MuJoCo's kinematics), the table, the
// obstacle and the goal, the gripper's path, and an orbit camera. MuJoCo's z axis points up.

import * as THREE from 'three';
import { OrbitControls } from '/vendor/OrbitControls.js';
import { frameAt } from './timeline.js';

// The camera looks from the front left of the table and from above, along this direction.
const kViewFrom = new THREE.Vector3(0.35, -0.8, 0.55).normalize();
const kFovDegrees = 40;

// Target and camera position that show the robot, the scene boxes and every option's gripper
// path (all options, so side-by-side views share one camera).
function framing(options) {
  const box = new THREE.Box3();
  for (const o of options) {
    for (const p of o.viewer.gripper_path) box.expandByPoint(new THREE.Vector3(p[0], p[1], p[2]));
    for (const b of o.viewer.boxes) {
      box.expandByPoint(new THREE.Vector3(...b.center.map((c, k) => c - b.half_size[k])));
      box.expandByPoint(new THREE.Vector3(...b.center.map((c, k) => c + b.half_size[k])));
    }
    for (const l of (o.viewer.arm && o.viewer.arm.links) || []) {
      if (l.pose) box.expandByPoint(new THREE.Vector3(l.pose[0], l.pose[1], l.pose[2]));
    }
  }
  const sphere = box.getBoundingSphere(new THREE.Sphere());
  const distance = (sphere.radius / Math.sin((kFovDegrees / 2) * (Math.PI / 180))) * 0.8;
  return { target: sphere.center, position: sphere.center.clone().addScaledVector(kViewFrom, distance) };
}

function linkGeometry(link) {
  if (link.type === 'box') {
    return new THREE.BoxGeometry(2 * link.size[0], 2 * link.size[1], 2 * link.size[2]);
  }
  // MuJoCo capsules run along their z axis, three.js's along y.
  const g = new THREE.CapsuleGeometry(link.size[0], 2 * link.size[1], 6, 16);
  g.rotateX(Math.PI / 2);
  return g;
}

function setPose(object, pose) {
  object.position.set(pose[0], pose[1], pose[2]);
  object.quaternion.set(pose[4], pose[5], pose[6], pose[3]);  // MuJoCo: w, x, y, z
}

// Renderers (each with its canvas and WebGL context) outlive their views: a new query reuses them,
// so the shaders compiled for the last one (seconds in software rendering) are not compiled again.
const pool = [];

function acquireRenderer() {
  const free = pool.find((r) => !r.busy);
  if (free) {
    free.busy = true;
    return free;
  }
  const canvas = document.createElement('canvas');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  const entry = { canvas, renderer, busy: true };
  pool.push(entry);
  return entry;
}

// Materials are kept too: disposing one frees its compiled program, which the next query would
// then compile again.
const materials = new Map();
function material(kind, params) {
  const key = `${kind} ${JSON.stringify(params)}`;
  if (!materials.has(key)) {
    materials.set(key, kind === 'basic' ? new THREE.MeshBasicMaterial(params) : new THREE.MeshStandardMaterial(params));
  }
  return materials.get(key);
}

const scratchA = new THREE.Quaternion();
const scratchB = new THREE.Quaternion();

export class FetchView {
  // frame: the element the view's canvas goes into; options: [{index, colour, label, viewer}];
  // tint: draw each arm in its option's colour (overlay); all: every option of the query.
  constructor(frame, options, { tint = false, peers = null, all = options } = {}) {
    this.slot = acquireRenderer();
    const canvas = this.slot.canvas;
    frame.append(canvas);
    this.canvas = canvas;
    this.options = options;
    this.dt = options[0].viewer.dt;
    this.duration = Math.max(...options.map((o) => Math.max(0, o.viewer.gripper_path.length - 1) * this.dt));
    this.renderer = this.slot.renderer;
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color('#e9edf2');
    this.camera = new THREE.PerspectiveCamera(kFovDegrees, 1, 0.05, 30);
    this.camera.up.set(0, 0, 1);
    const view = framing(all);
    this.camera.position.copy(view.position);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.copy(view.target);
    this.controls.update();
    // Every view of a query looks from the same place: moving one camera moves the others.
    this.peers = peers || [];
    this.peers.push(this);
    this.controls.addEventListener('change', () => {
      if (this.syncing) return;
      for (const p of this.peers) {
        if (p === this) continue;
        p.syncing = true;
        p.camera.position.copy(this.camera.position);
        p.controls.target.copy(this.controls.target);
        p.controls.update();
        p.syncing = false;
      }
    });
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x707070, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(0.5, -1.0, 3.0);
    this.scene.add(sun);
    this.buildScene(options[0].viewer);
    // Overlaid, the robot's fixed links are drawn once; each option's moving links in its colour.
    this.arms = options.map((o, k) => this.buildArm(o, tint, k === 0));
  }

  buildScene(v) {
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(2.2, 2.0), material('standard', { color: '#b9bec6', roughness: 1 }));
    floor.position.set(0.85, 0.75, 0);
    this.scene.add(floor);
    const colours = { table: '#d8cbb3', obstacle: '#5c6bc0', goal: '#e53935' };
    for (const b of v.boxes) {
      const look = material('standard', {
        color: colours[b.name] || '#999999', roughness: 0.8,
        transparent: b.name === 'obstacle', opacity: b.name === 'obstacle' ? 0.8 : 1,
      });
      const mesh = new THREE.Mesh(new THREE.BoxGeometry(2 * b.half_size[0], 2 * b.half_size[1], 2 * b.half_size[2]), look);
      mesh.position.set(b.center[0], b.center[1], b.center[2]);
      this.scene.add(mesh);
    }
  }

  buildArm(option, tint, withFixedLinks) {
    const arm = option.viewer.arm;
    const group = new THREE.Group();
    const moving = [];
    if (arm && arm.links) {
      for (const link of arm.links) {
        if (link.pose && !withFixedLinks) continue;
        const [r, g, b, a] = link.rgba;
        const tinted = tint && !link.pose;
        const look = material('standard', {
          color: tinted ? option.colour : `#${new THREE.Color(r, g, b).getHexString()}`, roughness: 0.6, metalness: 0.1,
          transparent: tinted || a < 1, opacity: tinted ? 0.75 : a,
        });
        const mesh = new THREE.Mesh(linkGeometry(link), look);
        if (link.pose) setPose(mesh, link.pose);
        else moving[link.moving] = mesh;
        group.add(mesh);
      }
    }
    this.scene.add(group);
    // the gripper's path in the option's colour, and a ball on it now
    const path = option.viewer.gripper_path.map((p) => new THREE.Vector3(p[0], p[1], p[2]));
    // A tube, since WebGL draws lines one pixel wide.
    if (path.length >= 2) {
      const curve = new THREE.CatmullRomCurve3(path);
      const tube = new THREE.Mesh(new THREE.TubeGeometry(curve, Math.min(300, 2 * path.length), 0.006, 6),
        material('basic', { color: option.colour }));
      this.scene.add(tube);
    }
    const ball = new THREE.Mesh(new THREE.SphereGeometry(0.025, 16, 12), material('standard', { color: option.colour }));
    this.scene.add(ball);
    return { frames: arm ? arm.frames : [], moving, path, ball };
  }

  draw(t) {
    const c = this.canvas;
    const w = c.clientWidth;
    const h = c.clientHeight;
    const size = this.renderer.getSize(new THREE.Vector2());
    if (size.x !== w || size.y !== h) {
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / Math.max(1, h);
      this.camera.updateProjectionMatrix();
    }
    for (const arm of this.arms) {
      const { i, j, a } = frameAt(t, this.dt, Math.max(1, arm.path.length));
      if (arm.frames.length) {
        const fi = arm.frames[Math.min(i, arm.frames.length - 1)];
        const fj = arm.frames[Math.min(j, arm.frames.length - 1)];
        arm.moving.forEach((mesh, k) => {
          const p = fi[k];
          const q = fj[k];
          mesh.position.set(p[0] + (q[0] - p[0]) * a, p[1] + (q[1] - p[1]) * a, p[2] + (q[2] - p[2]) * a);
          scratchA.set(p[4], p[5], p[6], p[3]);
          scratchB.set(q[4], q[5], q[6], q[3]);
          mesh.quaternion.slerpQuaternions(scratchA, scratchB, a);
        });
      }
      if (arm.path.length) arm.ball.position.lerpVectors(arm.path[i], arm.path[j], a);
    }
    this.renderer.render(this.scene, this.camera);
  }

  dispose() {
    this.controls.dispose();
    this.scene.traverse((o) => o.geometry?.dispose());
    this.slot.canvas.remove();
    this.slot.busy = false;
    const k = this.peers.indexOf(this);
    if (k >= 0) this.peers.splice(k, 1);
  }
}
