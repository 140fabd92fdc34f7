// The demonstration view before the queries, and "what the robot does now" at the end. The server
// steps the real domain (Driver and Lander live from the keys held, Fetch from the edited control
// chunks) and sends the geometry; this file only draws it and sends what the keys ask for.

import { Timeline } from './timeline.js';
import { DriverView, LanderView } from './draw2d.js';
import { FetchView } from './fetch3d.js';

const kYou = '#0072B2';
const kRobot = '#D55E00';

// One view of `entries` ({index, colour, label, viewer}) of `domain` in `frame`; `all` sets the
// shared framing.
export function domainView(domain, frame, entries, all = entries, fetchOptions = {}) {
  if (domain === 'fetch') return new FetchView(frame, entries, { all, ...fetchOptions });
  const canvas = document.createElement('canvas');
  frame.append(canvas);
  if (domain === 'driver') return new DriverView(canvas, entries, all);
  if (domain === 'lander') return new LanderView(canvas, entries);
  return null;
}

function labelledFrame(box, colour, label) {
  const frame = document.createElement('div');
  frame.className = 'view';
  frame.style.borderColor = colour;
  const span = document.createElement('span');
  span.className = 'label';
  span.style.background = colour;
  span.textContent = label;
  frame.append(span);
  box.append(frame);
  return frame;
}

// The geometry up to `seconds` of a live take (the rest of the rollout is the future at rest).
function reached(viewer, seconds) {
  const n = Math.floor(seconds / viewer.dt + 1e-6) + 1;
  const v = { ...viewer };
  if (viewer.agent) {
    v.agent = viewer.agent.slice(0, n);
    v.other = viewer.other.slice(0, n);
  }
  if (viewer.frames) v.frames = viewer.frames.slice(0, n);
  return v;
}

// What the arrow keys ask for, as the domain's inputs.
const kKeys = {
  driver: (held) => [(held.ArrowLeft ? 1 : 0) - (held.ArrowRight ? 1 : 0), (held.ArrowUp ? 1 : 0) - (held.ArrowDown ? 1 : 0)],
  lander: (held) => [held.ArrowUp ? 1 : -1, (held.ArrowRight ? 1 : 0) - (held.ArrowLeft ? 1 : 0)],
};
const kHelp = {
  driver: 'Drive the blue car with the arrow keys: ← → steer, ↑ speeds up, ↓ brakes. A take lasts 5 s (50 steps of 0.1 s).',
  lander: 'Fly the lander with the arrow keys: ↑ fires the main engine, ← → the side engines. Each 0.3 s the engines take the keys held then; a take lasts 3 s.',
  fetch: 'Set each control chunk of the arm with the sliders (gripper motion x, y, z and turn); the preview is the real simulation of those controls.',
};

export class DemoPanel {
  constructor(els, probe) {
    this.els = els;  // {section, help, status, views, takes, chunks, start, keep, finish, play, speed, scrubber, clock}
    this.probe = probe;
    this.state = null;
    this.viewer = null;
    this.held = {};
    this.sentInput = null;
    this.timeline = new Timeline({ play: els.play, speed: els.speed, scrubber: els.scrubber, clock: els.clock });
    this.viewKey = null;
    this.previewBusy = false;
    this.previewWanted = null;
    els.start.addEventListener('click', () => this.post('/api/demo/start', {}));
    els.keep.addEventListener('click', () => this.state && this.post('/api/demo/keep', { take: this.state.take }));
    els.finish.addEventListener('click', () => this.post('/api/demo/finish', {}));
  }

  active() { return !!this.state && !this.state.finished; }

  async post(url, body) {
    const r = await fetch(url, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    const reply = await r.json().catch(() => ({}));
    if (!r.ok) this.say(reply.error || `HTTP ${r.status}`, 'error');
    return { ok: r.ok, reply };
  }

  say(text, kind = '') {
    this.els.status.textContent = text;
    this.els.status.className = kind;
  }

  // A "demo" server-sent event: the state, with the geometry when it changed.
  onEvent(d) {
    const first = !this.state;
    this.state = d;
    if (d.viewer !== undefined) this.viewer = d.viewer;
    this.probe.demo = d;
    if (d.recording && d.sent_utime) this.probe.demoLatencies.push({ frame: d.frame, ms: Date.now() - d.sent_utime / 1000 });
    this.els.section.hidden = d.finished;
    document.body.dataset.demo = d.finished ? 'finished' : d.recording ? 'recording' : 'ready';
    if (d.finished) {
      // Nothing left to draw here (a hidden canvas has no size).
      if (this.viewKey !== 'finished') this.timeline.setViews([], 0);
      this.viewKey = 'finished';
      return;
    }
    if (first) {
      this.els.help.textContent = kHelp[d.domain] || '';
      if (d.mode === 'chunks') this.buildChunks();
    }
    this.els.start.hidden = d.mode !== 'live';
    this.els.start.disabled = d.recording;
    const current = d.takes.find((t) => t.take === d.take);
    this.els.keep.disabled = !current || !current.finished || current.kept;
    this.els.finish.disabled = d.recording || d.kept === 0;
    this.showTakes(d);
    this.sendInput();
    this.draw();
    if (d.recording) this.say(`Take ${d.take}: recording, ${d.shown_seconds.toFixed(1)} s`);
    else if (current && current.kept) this.say(`Take ${d.take} is kept (saved). Record another, or start learning.`, 'saved');
    else if (current && current.finished) this.say(`Take ${d.take} is done: keep it, or try again.`);
    else this.say(d.mode === 'live' ? 'Press “Start a take” (or Enter), then drive with the arrow keys.' : 'Move the sliders; keep the demonstration when you like it.');
    if (current && current.finished) document.body.dataset.demoTake = String(d.take);
  }

  showTakes(d) {
    const names = d.feature_names;
    this.els.takes.replaceChildren(...d.takes.filter((t) => t.finished).map((t) => {
      const li = document.createElement('li');
      const f = t.features.map((x, k) => `${names[k]} ${x.toFixed(2)}`).join(', ');
      li.textContent = `take ${t.take}${t.kept ? ' (kept)' : ''}: ${f}`;
      li.dataset.take = String(t.take);
      return li;
    }));
  }

  draw() {
    const d = this.state;
    if (!this.viewer) return;
    const recording = d.recording;
    const key = recording ? `${d.take}:live` : `${d.take}:${d.viewer_version}`;
    if (recording) {
      // Live: the take so far, at the time the server has reached.
      const full = { index: 0, colour: kYou, label: 'You', viewer: this.viewer };
      const now = { ...full, viewer: reached(this.viewer, d.shown_seconds) };
      if (this.viewKey !== key) {
        this.els.views.replaceChildren();
        const frame = labelledFrame(this.els.views, kYou, `Take ${d.take}`);
        // The whole take's length, so the scrubber shows how far the take has come.
        const length = d.control_steps * d.frames_per_control * d.frame_seconds;
        this.timeline.setViews([domainView(d.domain, frame, [now], [full])].filter(Boolean), length);
        this.viewKey = key;
      } else {
        this.timeline.views.forEach((v) => { if (v.options) v.options = [now]; });
      }
      this.timeline.playing = false;
      this.timeline.time = d.shown_seconds;
      this.timeline.updateControls();
      this.timeline.drawAll();
      return;
    }
    if (this.viewKey === key) return;
    this.viewKey = key;
    // A finished take (or Fetch's preview): played back in a loop.
    this.els.views.replaceChildren();
    const entry = { index: 0, colour: kYou, label: 'You', viewer: this.viewer };
    const frame = labelledFrame(this.els.views, kYou, d.take ? `Take ${d.take}` : 'At rest');
    const view = domainView(d.domain, frame, [entry]);
    this.timeline.setViews(view ? [view] : [], view ? view.duration : 0);
    document.body.dataset.demoDrawn = key;
  }

  // Fetch: one slider per input and chunk, each edit rolled out by the server for the preview.
  buildChunks() {
    const d = this.state;
    const table = this.els.chunks;
    table.hidden = false;
    const steps = d.control_steps;
    const inputs = d.inputs.length;
    this.controls = new Array(steps * inputs).fill(0);
    const head = document.createElement('tr');
    head.append(document.createElement('th'));
    for (let c = 0; c < steps; ++c) head.append(Object.assign(document.createElement('th'), { textContent: `chunk ${c + 1}` }));
    const rows = d.inputs.map((name, i) => {
      const tr = document.createElement('tr');
      tr.append(Object.assign(document.createElement('td'), { textContent: name }));
      for (let c = 0; c < steps; ++c) {
        const input = Object.assign(document.createElement('input'), { type: 'range', min: '-1', max: '1', step: '0.05', value: '0' });
        input.dataset.index = String(c * inputs + i);
        input.setAttribute('aria-label', `${name}, chunk ${c + 1}`);
        input.addEventListener('input', () => {
          this.controls[c * inputs + i] = Number(input.value);
          this.preview();
        });
        const td = document.createElement('td');
        td.append(input);
        tr.append(td);
      }
      return tr;
    });
    table.replaceChildren(head, ...rows);
    this.preview();
  }

  // One preview in flight; the newest edit goes next.
  async preview() {
    this.previewWanted = [...this.controls];
    if (this.previewBusy) return;
    this.previewBusy = true;
    while (this.previewWanted) {
      const controls = this.previewWanted;
      this.previewWanted = null;
      await this.post('/api/demo/preview', { controls });
    }
    this.previewBusy = false;
  }

  // Arrow keys while a take runs, Enter to start one. True when the key was ours.
  handleKey(e, down) {
    if (!this.active() || this.state.mode !== 'live') return false;
    if (down && e.key === 'Enter' && !this.state.recording) {
      this.post('/api/demo/start', {});
      return true;
    }
    if (!e.key.startsWith('Arrow')) return false;
    this.held[e.key] = down;
    this.sendInput();
    return true;
  }

  // What the keys held ask for, when it changed (or a new take started with keys held).
  sendInput() {
    const d = this.state;
    if (!d || !d.recording || !kKeys[d.domain]) return;
    const input = kKeys[d.domain](this.held);
    if (this.sentTake === d.take && JSON.stringify(input) === JSON.stringify(this.sentInput)) return;
    if (this.sentTake !== d.take && JSON.stringify(input) === JSON.stringify(d.rest)) {
      this.sentTake = d.take;
      this.sentInput = input;
      return;  // the take starts at rest anyway
    }
    this.sentTake = d.take;
    this.sentInput = input;
    this.post('/api/demo/input', { take: d.take, input });
  }
}

// "What the robot does now": the trajectory best under the learned mean, beside the demonstration.
export class FinalPanel {
  constructor(els) {
    this.els = els;  // {section, text, views, play, speed, scrubber, clock}
    this.timeline = new Timeline({ play: els.play, speed: els.speed, scrubber: els.scrubber, clock: els.clock });
    this.shown = null;
  }

  async onState(s) {
    const status = s.final || 'none';
    this.els.section.hidden = status === 'none';
    if (status === 'computing') this.els.text.textContent = 'The robot is working out what it would do now…';
    if (status.startsWith('failed')) this.els.text.textContent = `What the robot does now cannot be shown (${status}).`;
    if (status !== 'ready' || this.shown === s.session) return;
    this.shown = s.session;
    const f = await (await fetch('/api/final')).json();
    if (!f) return;
    const names = f.feature_names;
    const weights = f.weights.map((w, k) => `${names[k]} ${w.toFixed(2)}`).join(', ');
    this.els.text.textContent = `Best under the learned weights (${weights}; posterior version ${f.posterior_version}): the robot scores ${f.robot.reward.toFixed(2)}` +
      (f.demonstration ? `, your demonstration ${f.demonstration.reward.toFixed(2)}.` : '.');
    this.els.views.replaceChildren();
    const entries = [{ index: 0, colour: kRobot, label: 'The robot now', viewer: f.robot.viewer }];
    if (f.demonstration) entries.push({ index: 1, colour: kYou, label: 'Your demonstration', viewer: f.demonstration.viewer });
    const views = entries.map((e) => domainView(f.domain, labelledFrame(this.els.views, e.colour, e.label), [e], entries)).filter(Boolean);
    this.timeline.setViews(views, Math.max(0, ...views.map((v) => v.duration)));
    document.body.dataset.final = 'drawn';
  }
}
