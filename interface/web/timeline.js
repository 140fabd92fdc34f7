// One clock for every view of a query, so the options play in sync: play/pause, speed, a scrubber,
// looping with a short hold on the last frame. Views register a draw(t) callback.

const kHoldSeconds = 0.8;  // the last frame stays this long before the loop starts again

export class Timeline {
  constructor(controls) {
    this.controls = controls;  // {play, speed, scrubber, clock} elements
    this.duration = 0;
    this.time = 0;
    this.speed = 1;
    this.playing = true;
    this.views = [];
    this.last = null;
    this.frames = 0;  // frames drawn, for the frame-rate figure
    controls.play.addEventListener('click', () => this.toggle());
    controls.speed.addEventListener('change', () => { this.speed = Number(controls.speed.value); });
    controls.scrubber.addEventListener('input', () => {
      this.time = (Number(controls.scrubber.value) / 1000) * this.duration;
      this.playing = false;
      this.updateControls();
      this.drawAll();
    });
    requestAnimationFrame((now) => this.tick(now));
  }

  // New views and their common length (the longest option; shorter ones hold their last frame).
  setViews(views, duration) {
    for (const v of this.views) v.dispose?.();
    this.views = views;
    this.duration = Math.max(duration, 1e-6);
    this.time = 0;
    this.playing = true;
    this.updateControls();
    this.drawAll();
  }

  toggle() {
    this.playing = !this.playing;
    if (this.playing && this.time >= this.duration) this.time = 0;
    this.updateControls();
  }

  updateControls() {
    const c = this.controls;
    c.play.textContent = this.playing ? 'Pause' : 'Play';
    c.scrubber.value = String(Math.round((Math.min(this.time, this.duration) / this.duration) * 1000));
    c.clock.textContent = `${Math.min(this.time, this.duration).toFixed(2)} s`;
  }

  drawAll() {
    const t = Math.min(this.time, this.duration);
    for (const v of this.views) v.draw(t);
  }

  tick(now) {
    if (this.last !== null && this.playing && this.views.length) {
      this.time += ((now - this.last) / 1000) * this.speed;
      if (this.time > this.duration + kHoldSeconds) this.time = 0;
      this.updateControls();
    }
    this.last = now;
    if (this.views.length && (this.playing || this.views.some((v) => v.animating?.()))) {
      this.drawAll();
      this.frames += 1;
    }
    requestAnimationFrame((n) => this.tick(n));
  }
}

// The frame pair and blend at time t of a series sampled every dt seconds (clamped to its ends).
export function frameAt(t, dt, count) {
  const f = Math.max(0, Math.min(count - 1, t / dt));
  const i = Math.min(count - 1, Math.floor(f));
  const j = Math.min(count - 1, i + 1);
  return { i, j, a: f - i };
}

export function lerp(x, y, a) { return x + (y - x) * a; }

// Angles blended along the shorter way round.
export function lerpAngle(x, y, a) {
  let d = y - x;
  while (d > Math.PI) d -= 2 * Math.PI;
  while (d < -Math.PI) d += 2 * Math.PI;
  return x + d * a;
}
