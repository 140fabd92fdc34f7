// The "learned so far" panel: the posterior's mean direction and spread per feature, m after each
// answer (when the person is simulated or w_true is known), the wait for each query, and the
// workers. Everything comes from the server's state (LearningView); this file only lays it out.

function cell(tag, text, className) {
  const e = document.createElement(tag);
  e.textContent = text;
  if (className) e.className = className;
  return e;
}

// A bar from the centre of a [-1, 1] track to the mean, with a whisker of ±sd.
function bar(mean, sd) {
  const track = cell('span', '', 'track');
  const pct = (x) => `${(50 + 50 * Math.max(-1, Math.min(1, x))).toFixed(1)}%`;
  const fill = cell('span', '', `fill ${mean < 0 ? 'negative' : 'positive'}`);
  fill.style.left = pct(Math.min(0, mean));
  fill.style.right = `calc(100% - ${pct(Math.max(0, mean))})`;
  const whisker = cell('span', '', 'whisker');
  whisker.style.left = pct(mean - sd);
  whisker.style.right = `calc(100% - ${pct(mean + sd)})`;
  track.append(fill, whisker);
  return track;
}

// How long ago each worker was heard, and whether it counts as lost, as of now (this machine's
// clock, the one dempref-web stamped the heartbeats with).
function heard(w, lostSeconds) {
  const ago = Math.max(0, (Date.now() - w.heard_utime / 1000) / 1000);
  return { ago, lost: w.lost || ago > lostSeconds };
}

export function renderLearning(el, learning, featureNames) {
  el.box.hidden = !learning;
  if (!learning) return;
  const post = learning.posterior;
  const last = post.length ? post[post.length - 1] : null;
  el.posterior.replaceChildren();
  if (last) {
    const head = document.createElement('tr');
    head.append(cell('th', 'feature'), cell('th', `weight (posterior version ${last.version})`), cell('th', 'mean'), cell('th', '± sd'));
    el.posterior.append(head);
    last.mean.forEach((m, k) => {
      const tr = document.createElement('tr');
      const td = document.createElement('td');
      td.append(bar(m, last.sd[k]));
      tr.append(cell('td', featureNames[k] || `feature ${k + 1}`), td, cell('td', m.toFixed(3)), cell('td', last.sd[k].toFixed(3)));
      el.posterior.append(tr);
    });
  } else {
    el.posterior.append(cell('caption', 'The posterior is shown once the coordinator sends it to a worker.'));
  }
  el.m.textContent = learning.m.length
    ? `m after each answer: ${learning.m.map((e) => `${e.answers}: ${e.m.toFixed(3)}`).join(' · ')}`
    : '';
  el.latency.textContent = learning.latency.length
    ? `Waiting for each query (s): ${learning.latency.map((e) => `${e.query_id}: ${e.seconds.toFixed(2)}`).join(' · ')}`
    : '';
  el.workers.replaceChildren();
  if (learning.workers.length) {
    const head = document.createElement('tr');
    for (const h of ['worker', 'host', 'threads', 'state', 'starts running', 'last heartbeat']) head.append(cell('th', h));
    el.workers.append(head);
    for (const w of learning.workers) {
      const { ago, lost } = heard(w, learning.worker_lost_seconds);
      const tr = document.createElement('tr');
      tr.className = lost ? 'lost' : w.busy ? 'busy' : 'idle';
      tr.append(cell('td', w.id), cell('td', w.host), cell('td', String(w.threads)),
        cell('td', lost ? 'lost' : w.busy ? `busy: ${w.status}` : w.status || 'idle'),
        cell('td', String(w.starts_in_progress)), cell('td', `${ago.toFixed(1)} s ago`));
      el.workers.append(tr);
    }
  }
}
