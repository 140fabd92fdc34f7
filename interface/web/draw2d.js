// The 2D views: Driver from above, Lander from the side, drawn on a canvas from the geometry the
// server computed with the real domain (Domain::ViewerJson). A view shows one option (side by
// side) or all of them over each other, each in its own colour.

import { frameAt, lerp, lerpAngle } from './timeline.js';

// Keeps the canvas's pixel size equal to its CSS size times the device pixel ratio.
function fitCanvas(canvas) {
  const ratio = Math.min(window.devicePixelRatio || 1, 2);
  const w = Math.max(1, Math.round(canvas.clientWidth * ratio));
  const h = Math.max(1, Math.round(canvas.clientHeight * ratio));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  return { w, h, ratio };
}

// World box -> canvas transform, uniform scale, y up, centred.
function makeTransform(box, w, h, pad) {
  const sx = (w - 2 * pad) / (box.x1 - box.x0);
  const sy = (h - 2 * pad) / (box.y1 - box.y0);
  const s = Math.min(sx, sy);
  const ox = (w - s * (box.x1 - box.x0)) / 2;
  const oy = (h - s * (box.y1 - box.y0)) / 2;
  return {
    s,
    x: (x) => ox + (x - box.x0) * s,
    y: (y) => h - oy - (y - box.y0) * s,
  };
}

function polygon(ctx, T, points) {
  ctx.beginPath();
  points.forEach(([x, y], k) => (k ? ctx.lineTo(T.x(x), T.y(y)) : ctx.moveTo(T.x(x), T.y(y))));
  ctx.closePath();
}

function polyline(ctx, T, points) {
  ctx.beginPath();
  points.forEach(([x, y], k) => (k ? ctx.lineTo(T.x(x), T.y(y)) : ctx.moveTo(T.x(x), T.y(y))));
}

// Seconds from the first to the last frame of a series.
export function seriesDuration(count, dt) { return Math.max(0, count - 1) * dt; }

// ---- Driver ----------------------------------------------------------------------------------

export class DriverView {
  // options: [{index, colour, label, viewer}]: what this view draws; all: every option of the
  // query, so side-by-side views share one frame of the road and compare at a glance.
  constructor(canvas, options, all = options) {
    this.canvas = canvas;
    this.options = options;
    const v = options[0].viewer;
    this.dt = v.dt;
    let y0 = Infinity;
    let y1 = -Infinity;
    for (const o of all) {
      for (const p of o.viewer.agent.concat(o.viewer.other)) {
        y0 = Math.min(y0, p.y);
        y1 = Math.max(y1, p.y);
      }
    }
    const edges = v.road_edges || [-0.255, 0.255];
    const margin = 0.12;
    // At least a square of road around the cars, so a short drive is not blown up.
    const span = Math.max(y1 - y0 + 0.3, edges[1] - edges[0] + 2 * margin);
    const mid = (y0 + y1) / 2;
    this.box = { x0: edges[0] - margin, x1: edges[1] + margin, y0: mid - span / 2, y1: mid + span / 2 };
    this.edges = edges;
    this.duration = Math.max(...options.map((o) => seriesDuration(o.viewer.agent.length, this.dt)));
  }

  car(ctx, T, p, size, fill, stroke) {
    const [len, wid] = size;
    ctx.save();
    ctx.translate(T.x(p.x), T.y(p.y));
    ctx.rotate(-p.heading);  // canvas y points down
    ctx.fillStyle = fill;
    ctx.strokeStyle = stroke;
    ctx.lineWidth = Math.max(1.5, T.s * 0.004);
    const l = len * T.s;
    const w = wid * T.s;
    ctx.beginPath();
    ctx.roundRect(-l / 2, -w / 2, l, w, Math.max(0, Math.min(l, w) * 0.25));
    ctx.fill();
    ctx.stroke();
    // windscreen: shows which way the car faces
    ctx.fillStyle = 'rgba(255,255,255,0.85)';
    ctx.fillRect(l * 0.12, -w * 0.35, l * 0.16, w * 0.7);
    ctx.restore();
  }

  pose(series, t) {
    const { i, j, a } = frameAt(t, this.dt, series.length);
    const p = series[i];
    const q = series[j];
    return { x: lerp(p.x, q.x, a), y: lerp(p.y, q.y, a), heading: lerpAngle(p.heading, q.heading, a) };
  }

  trail(ctx, T, series, t, colour, dashed) {
    const pts = series.map((p) => [p.x, p.y]);
    ctx.save();
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    ctx.setLineDash(dashed ? [6, 6] : []);
    ctx.strokeStyle = colour;
    ctx.globalAlpha = 0.3;
    ctx.lineWidth = 2;
    polyline(ctx, T, pts);
    ctx.stroke();
    const now = this.pose(series, t);
    const { i } = frameAt(t, this.dt, series.length);
    ctx.globalAlpha = 0.95;
    ctx.lineWidth = 4;
    polyline(ctx, T, pts.slice(0, i + 1).concat([[now.x, now.y]]));
    ctx.stroke();
    ctx.restore();
  }

  draw(t) {
    const { w, h } = fitCanvas(this.canvas);
    const ctx = this.canvas.getContext('2d');
    const T = makeTransform(this.box, w, h, 6);
    ctx.fillStyle = '#7fa86b';  // grass
    ctx.fillRect(0, 0, w, h);
    const [e0, e1] = this.edges;
    ctx.fillStyle = '#5b5d61';
    ctx.fillRect(T.x(e0), 0, T.x(e1) - T.x(e0), h);
    ctx.strokeStyle = '#ffffff';
    ctx.lineWidth = 3;
    for (const x of [e0, e1]) {
      ctx.beginPath();
      ctx.moveTo(T.x(x), 0);
      ctx.lineTo(T.x(x), h);
      ctx.stroke();
    }
    const v = this.options[0].viewer;
    const centres = v.lane_centres;
    ctx.setLineDash([14, 12]);
    ctx.lineWidth = 2;
    for (let k = 0; k + 1 < centres.length; ++k) {
      const x = (centres[k] + centres[k + 1]) / 2;
      ctx.beginPath();
      ctx.moveTo(T.x(x), 0);
      ctx.lineTo(T.x(x), h);
      ctx.stroke();
    }
    ctx.setLineDash([]);
    // The other car, in grey: usually the same in every option (the query's scenario), but the
    // iterated-correction option keeps its own, so each option's is drawn with its colour's outline.
    const same = (a, b) => a.length === b.length && a.every((p, k) => p.x === b[k].x && p.y === b[k].y);
    const others = this.options.filter((o, k) => !this.options.slice(0, k).some((p) => same(p.viewer.other, o.viewer.other)));
    for (const o of others) this.trail(ctx, T, o.viewer.other, t, '#e8e8e8', true);
    for (const o of this.options) this.trail(ctx, T, o.viewer.agent, t, o.colour, false);
    for (const o of others) {
      const owners = this.options.filter((p) => same(p.viewer.other, o.viewer.other));
      this.car(ctx, T, this.pose(o.viewer.other, t), v.car_size, '#3a3a3c', owners.length === 1 && others.length > 1 ? o.colour : '#ffffff');
    }
    for (const o of this.options) this.car(ctx, T, this.pose(o.viewer.agent, t), v.car_size, o.colour, '#ffffff');
  }
}

// ---- Lander ----------------------------------------------------------------------------------

const kEndings = { crashed: 'crashed', out_of_bounds: 'flew out', asleep: 'came to rest' };

export class LanderView {
  constructor(canvas, options) {
    this.canvas = canvas;
    this.options = options;
    const v = options[0].viewer;
    this.dt = v.dt || 1 / 50;
    this.box = { x0: 0, x1: v.world.width, y0: 0, y1: v.world.height };
    this.duration = Math.max(...options.map((o) => seriesDuration(o.viewer.frames.length, this.dt)));
  }

  // The frame nearest t, with every point blended between the two frames around it.
  frame(frames, t) {
    const { i, j, a } = frameAt(t, this.dt, frames.length);
    const f = frames[i];
    const g = frames[j];
    const mix = (p, q) => [lerp(p[0], q[0], a), lerp(p[1], q[1], a)];
    return {
      lander: f.lander.map((p, k) => mix(p, g.lander[k])),
      legs: f.legs.map((leg, l) => leg.map((p, k) => mix(p, g.legs[l][k]))),
      contact: a < 0.5 ? f.leg_contact : g.leg_contact,
      flames: a < 0.5 ? f.flames : g.flames,
      index: i,
    };
  }

  draw(t) {
    const { w, h } = fitCanvas(this.canvas);
    const ctx = this.canvas.getContext('2d');
    const v = this.options[0].viewer;
    const T = makeTransform(this.box, w, h, 0);
    ctx.fillStyle = '#0d1b2a';
    ctx.fillRect(0, 0, w, h);
    // outside gym's world (the episode ends there): shaded
    ctx.fillStyle = '#1f2a36';
    ctx.fillRect(0, 0, T.x(0), h);
    ctx.fillRect(T.x(v.world.width), 0, w - T.x(v.world.width), h);
    // terrain, down to the canvas's bottom edge
    const bottom = this.box.y0 - v.world.height;
    const ground = v.terrain.concat([[v.world.width, bottom], [0, bottom]]);
    ctx.fillStyle = '#a9a9a4';
    polygon(ctx, T, ground);
    ctx.fill();
    ctx.strokeStyle = '#e6e6e1';
    ctx.lineWidth = 2;
    polyline(ctx, T, v.terrain);
    ctx.stroke();
    // landing pad and its flags (gym: poles 50 px tall, 25 x 10 px flags)
    const pad = v.helipad;
    const S = 30;
    ctx.strokeStyle = '#ffd23f';
    ctx.lineWidth = 4;
    ctx.beginPath();
    ctx.moveTo(T.x(pad.x1), T.y(pad.y));
    ctx.lineTo(T.x(pad.x2), T.y(pad.y));
    ctx.stroke();
    for (const x of [pad.x1, pad.x2]) {
      const top = pad.y + 50 / S;
      ctx.strokeStyle = '#ffffff';
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(T.x(x), T.y(pad.y));
      ctx.lineTo(T.x(x), T.y(top));
      ctx.stroke();
      ctx.fillStyle = '#ccc000';
      polygon(ctx, T, [[x, top], [x, top - 10 / S], [x + 25 / S, top - 5 / S]]);
      ctx.fill();
    }
    for (const o of this.options) {
      const frames = o.viewer.frames;
      const f = this.frame(frames, t);
      // trail of the body's centre
      const centre = (fr) => [fr.lander.reduce((s, p) => s + p[0], 0) / fr.lander.length,
        fr.lander.reduce((s, p) => s + p[1], 0) / fr.lander.length];
      ctx.save();
      ctx.strokeStyle = o.colour;
      ctx.globalAlpha = 0.8;
      ctx.lineWidth = 2.5;
      polyline(ctx, T, frames.slice(0, f.index + 1).map(centre).concat([centre(f)]));
      ctx.stroke();
      ctx.restore();
      for (const flame of f.flames) {
        const grad = ctx.createLinearGradient(T.x(flame.from[0]), T.y(flame.from[1]), T.x(flame.to[0]), T.y(flame.to[1]));
        grad.addColorStop(0, '#fff3b0');
        grad.addColorStop(0.4, '#ffb000');
        grad.addColorStop(1, 'rgba(255,80,0,0)');
        ctx.strokeStyle = grad;
        ctx.lineCap = 'round';
        ctx.lineWidth = Math.max(3, T.s * (flame.engine === 'main' ? 0.35 : 0.18) * flame.power);
        ctx.beginPath();
        ctx.moveTo(T.x(flame.from[0]), T.y(flame.from[1]));
        ctx.lineTo(T.x(flame.to[0]), T.y(flame.to[1]));
        ctx.stroke();
      }
      f.legs.forEach((leg, k) => {
        ctx.fillStyle = o.colour;
        ctx.strokeStyle = f.contact[k] ? '#3ddc84' : '#ffffff';
        ctx.lineWidth = 2;
        polygon(ctx, T, leg);
        ctx.fill();
        ctx.stroke();
      });
      ctx.fillStyle = o.colour;
      ctx.strokeStyle = '#ffffff';
      ctx.lineWidth = 2;
      polygon(ctx, T, f.lander);
      ctx.fill();
      ctx.stroke();
    }
    // How each option's episode ended, once it has.
    const ended = this.options.filter((o) => t >= seriesDuration(o.viewer.frames.length, this.dt) && o.viewer.termination !== 'running');
    ctx.font = `${Math.round(13 * (window.devicePixelRatio || 1))}px system-ui, sans-serif`;
    ctx.textAlign = 'right';
    ended.forEach((o, k) => {
      ctx.fillStyle = o.colour;
      ctx.fillText(`${o.label}: ${kEndings[o.viewer.termination] || o.viewer.termination}`, w - 10, 22 + k * 18);
    });
  }
}
