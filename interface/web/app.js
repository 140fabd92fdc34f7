// The page: follows the server's state (server-sent events), loads each new query's geometry,
// plays its options in sync (side by side or overlaid), and hands the answer panel what to show.
// All domain work happened on the server; this file only draws and collects answers.

import { Timeline } from './timeline.js';
import { DriverView, LanderView } from './draw2d.js';
import { FetchView } from './fetch3d.js';
import { AnswerPanel, kAboutTheSame } from './answer.js';
import { renderLearning } from './learning.js';
import { DemoPanel, FinalPanel, domainView } from './demo.js';

// Okabe–Ito: colours told apart with every common colour blindness; option i keeps colour i.
const kColours = ['#0072B2', '#E69F00', '#009E73', '#CC79A7', '#D55E00', '#56B4E9', '#8c6d1f', '#000000'];
const colourOf = (i) => kColours[i % kColours.length];
const labelOf = (i) => `Option ${i + 1}`;
const kDomainNames = { driver: 'Driver', lander: 'Lander', fetch: 'Fetch' };

const $ = (id) => document.getElementById(id);

// What tests and the measurement read: per query, when query_t was published and when every
// option had been drawn (milliseconds since the epoch), and the frames drawn so far.
const probe = { timings: [], state: null, queryId: null, demo: null, demoLatencies: [] };
window.dempref = probe;

const timeline = new Timeline({ play: $('play'), speed: $('speed'), scrubber: $('scrubber'), clock: $('clock') });
Object.defineProperty(probe, 'frames', { get: () => timeline.frames });

const panel = new AnswerPanel({
  panel: $('answer'), instructions: $('instructions'), rankingUi: $('ranking-ui'), pool: $('pool'),
  ranking: $('ranking'), pickUi: $('pick-ui'), send: $('send'), reset: $('reset'), status: $('answer-status'),
}, postAnswer);

const demo = new DemoPanel({
  section: $('demo'), help: $('demo-help'), status: $('demo-status'), views: $('demo-views'), takes: $('demo-takes'),
  chunks: $('demo-chunks'), start: $('demo-start'), keep: $('demo-keep'), finish: $('demo-finish'),
  play: $('demo-play'), speed: $('demo-speed'), scrubber: $('demo-scrubber'), clock: $('demo-clock'),
}, probe);
const final = new FinalPanel({
  section: $('final'), text: $('final-text'), views: $('final-views'),
  play: $('final-play'), speed: $('final-speed'), scrubber: $('final-scrubber'), clock: $('final-clock'),
});

let query = null;  // the page query shown (GET /api/query)
let loading = false;

async function postAnswer(answer) {
  const response = await fetch('/api/answer', {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ session: query.session, query_id: query.query_id, answer }),
  });
  const body = await response.json().catch(() => ({}));
  return { ok: response.ok, error: body.error, recorded: body.recorded };
}

function layout() { return document.querySelector('input[name="layout"]:checked').value; }

function makeView(frame, options, shared) {
  return domainView(query.domain, frame, options, shared.all, { tint: options.length > 1, peers: shared.peers });
}

function buildViews() {
  timeline.setViews([], 0);  // gives the old views' renderers back first
  const box = $('views');
  box.replaceChildren();
  box.classList.toggle('overlay', layout() === 'overlay');
  const drawable = query.options.filter((o) => o.viewer);
  const entries = drawable.map((o) => ({ index: o.index, colour: colourOf(o.index), label: labelOf(o.index), viewer: o.viewer }));
  const groups = layout() === 'overlay' ? [entries] : entries.map((e) => [e]);
  const shared = { peers: [], all: entries };
  const views = [];
  for (const group of groups) {
    if (!group.length) continue;
    const frame = document.createElement('div');
    frame.className = 'view';
    frame.dataset.options = group.map((e) => e.index).join(' ');
    if (group.length === 1) {
      frame.style.borderColor = group[0].colour;
      const label = document.createElement('span');
      label.className = 'label';
      label.style.background = group[0].colour;
      label.textContent = group[0].label;
      frame.append(label);
    } else {
      const legend = document.createElement('div');
      legend.className = 'legend';
      for (const e of group) {
        const s = document.createElement('span');
        s.style.background = e.colour;
        s.textContent = e.label;
        legend.append(s);
      }
      frame.append(legend);
    }
    box.append(frame);
    try {
      const view = makeView(frame, group, shared);
      if (view) views.push(view);
    } catch (e) {
      showWarnings([`cannot draw ${group.map((g) => g.label).join(', ')}: ${e.message}`]);
    }
  }
  const duration = Math.max(0, ...views.map((v) => v.duration));
  timeline.setViews(views, duration);
}

function showWarnings(list) {
  const w = $('warnings');
  w.hidden = !list.length;
  w.replaceChildren(...list.map((text) => Object.assign(document.createElement('div'), { textContent: text })));
}

function featureTable(q) {
  const table = $('feature-table');
  const head = document.createElement('tr');
  head.append(Object.assign(document.createElement('th'), { textContent: 'feature' }));
  q.options.forEach((o) => {
    const th = document.createElement('th');
    th.textContent = labelOf(o.index);
    th.style.color = colourOf(o.index);
    head.append(th);
  });
  const rows = q.feature_names.map((name, c) => {
    const tr = document.createElement('tr');
    tr.append(Object.assign(document.createElement('td'), { textContent: name }));
    q.features.forEach((f) => tr.append(Object.assign(document.createElement('td'), { textContent: f[c].toPrecision(4) })));
    return tr;
  });
  table.replaceChildren(head, ...rows);
}

function showQuery(q) {
  const previous = query && probe.state && probe.state.answers.find((r) => r.query_id === query.query_id);
  query = q;
  $('waiting').hidden = true;
  $('query').hidden = false;
  showWarnings(q.warnings || []);
  buildViews();
  featureTable(q);
  panel.setQuery(q, colourOf, labelOf);
  if (previous && previous.status === 'saved') panel.setStatus(`Your answer to query ${previous.query_id} was saved. Here is the next one.`, 'saved');
  if (probe.state && probe.state.answer) panel.setRecorded(probe.state.answer);
  showLearning();  // with this query's feature names
  document.body.dataset.queryId = String(q.query_id);
  document.body.dataset.domain = q.domain;
  // "Drawn" is the frame after every view drew its first picture.
  requestAnimationFrame(() => requestAnimationFrame(() => {
    probe.timings.push({
      query_id: q.query_id, published_ms: q.published_utime / 1000, received_ms: q.received_utime / 1000,
      ready_ms: q.ready_utime / 1000, fetched_ms: q.fetched_ms, drawn_ms: Date.now(),
    });
    document.body.dataset.drawn = String(q.query_id);
  }));
}

function statusText(s) {
  if (s.done) return 'The session is finished. Thank you!';
  const st = s.status;
  const parts = [];
  if (s.query) parts.push(kDomainNames[s.query.domain] || s.query.domain);
  if (st) {
    if (st.num_queries > 0) parts.push(`query ${Math.min(st.query_index + 1, st.num_queries)} of ${st.num_queries}`);
    if (st.state === 'generating') parts.push('the robot is choosing the next query…');
    if (st.m_known) parts.push(`m = ${st.m.toFixed(3)}`);
    parts.push(`${st.workers_alive} worker${st.workers_alive === 1 ? '' : 's'}`);
  }
  return parts.join(' · ') || 'Waiting for the session…';
}

// Queries are named by their id, as the coordinator numbers them (its iteration: 1 for the first).
function showLearning() {
  if (!probe.state) return;
  renderLearning({ box: $('learning'), posterior: $('posterior-table'), m: $('m-line'), latency: $('latency-line'), workers: $('workers-table') },
    probe.state.learning, (query && query.feature_names) || []);
}
// The heartbeats' ages move on between states.
setInterval(showLearning, 1000);

function showHistory(s) {
  const list = $('history');
  $('history-box').hidden = !s.answers.length;
  list.replaceChildren(...s.answers.map((r) => {
    const li = document.createElement('li');
    li.textContent = `query ${r.query_id}: ${r.answer[0] === kAboutTheSame ? 'about the same' : r.answer.map((i) => i + 1).join(' > ')} (${r.status})`;
    return li;
  }));
}

async function onState(s) {
  probe.state = s;
  $('status').textContent = statusText(s);
  document.body.dataset.done = String(s.done);
  showHistory(s);
  showLearning();
  if (s.done) {
    $('waiting-text').textContent = 'The session is finished. Thank you!';
    if (!s.query) $('waiting').hidden = false;
  } else if (!s.query) {
    $('waiting').hidden = demo.active();
    if (demo.state && demo.state.finished) $('waiting-text').textContent = 'The session is starting from your demonstration: the first query comes next…';
  }
  final.onState(s);
  const wanted = s.query && (!query || query.query_id !== s.query.query_id || query.session !== s.session);
  if (wanted && !loading) {
    loading = true;
    try {
      const q = await (await fetch('/api/query')).json();
      if (q) {
        q.fetched_ms = Date.now();
        showQuery(q);
      }
    } finally {
      loading = false;
    }
    if (probe.state !== s) return onState(probe.state);  // a newer state came meanwhile
  }
  if (query && s.answer && s.answer.query_id === query.query_id) panel.setRecorded(s.answer);
}

function connect() {
  const events = new EventSource('/api/events');
  events.addEventListener('state', (e) => onState(JSON.parse(e.data)));
  events.addEventListener('demo', (e) => {
    demo.onEvent(JSON.parse(e.data));
    if (!query) $('waiting').hidden = demo.active();
  });
  events.addEventListener('open', () => { document.body.dataset.connected = 'true'; });
  events.addEventListener('error', () => {
    document.body.dataset.connected = 'false';
    if (!probe.state || !probe.state.done) $('status').textContent = 'Connection to dempref-web lost; retrying…';
  });
}

document.querySelectorAll('input[name="layout"]').forEach((r) => r.addEventListener('change', () => query && buildViews()));
document.addEventListener('keyup', (e) => { if (demo.handleKey(e, false)) e.preventDefault(); });
document.addEventListener('keydown', (e) => {
  if (!e.repeat && demo.handleKey(e, true)) {
    e.preventDefault();
    return;
  }
  if (demo.active() && demo.state.mode === 'live' && e.key.startsWith('Arrow')) {
    e.preventDefault();
    return;
  }
  if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) {
    if (e.key !== 'Enter' && !/^[1-9]$/.test(e.key)) return;
  }
  if (e.key === ' ' && !(e.target instanceof HTMLButtonElement)) {
    timeline.toggle();
    e.preventDefault();
    return;
  }
  if (panel.handleKey(e)) e.preventDefault();
});
connect();
