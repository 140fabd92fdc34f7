// Collecting the person's answer: drag the options into an order (SortableJS) for rankings, click
// one for pick-best, or "About the same" where the model allows it (docs/weak_answers.md); keyboard
// too (digits pick or rank, S says about the same, Backspace takes the last back, Escape starts
// over, Enter sends). The send button only works for a complete, valid answer; the server
// checks it again. Once this query has an answer (from this tab or another), the panel shows it
// and cannot send another.

import Sortable from '/vendor/sortable.core.esm.js';

// The answer index of "about the same" (learning/answer_model.hpp kAboutTheSame).
export const kAboutTheSame = -1;

export class AnswerPanel {
  constructor(el, onSend) {
    this.el = el;  // {panel, instructions, rankingUi, pool, ranking, pickUi, send, reset, status}
    this.onSend = onSend;
    this.query = null;
    this.recorded = null;
    this.picked = null;
    this.sending = false;
    const group = { name: 'rank', pull: true, put: true };
    const options = {
      group, animation: 120, forceFallback: true, fallbackTolerance: 3,
      onSort: () => this.update(),
    };
    this.sortables = [Sortable.create(el.pool, options), Sortable.create(el.ranking, options)];
    el.send.addEventListener('click', () => this.send());
    el.reset.addEventListener('click', () => this.reset());
  }

  // A new query: every option back in the pool (or none picked).
  setQuery(query, colourOf, labelOf) {
    this.query = query;
    this.recorded = null;
    this.picked = null;
    this.sending = false;
    this.colourOf = colourOf;
    this.labelOf = labelOf;
    const ranking = query.answer_model === 'ranking';
    this.weak = query.answer_model.endsWith('_weak');
    this.el.rankingUi.hidden = !ranking;
    this.el.pickUi.hidden = ranking;
    this.el.pool.replaceChildren();
    this.el.ranking.replaceChildren();
    this.el.pickUi.replaceChildren();
    for (let i = 0; i < query.num_options; ++i) {
      if (ranking) {
        const li = this.chip('li', i);
        li.addEventListener('click', () => this.rank(i));
        this.el.pool.append(li);
      } else {
        const b = this.chip('button', i);
        b.type = 'button';
        b.setAttribute('aria-pressed', 'false');
        b.addEventListener('click', () => this.pick(i));
        this.el.pickUi.append(b);
      }
    }
    if (this.weak) {
      const b = document.createElement('button');
      b.type = 'button';
      b.className = 'chip same';
      b.dataset.option = String(kAboutTheSame);
      b.textContent = 'About the same';
      b.setAttribute('aria-pressed', 'false');
      b.addEventListener('click', () => this.pick(kAboutTheSame));
      this.el.pickUi.append(b);
    }
    this.setStatus('', '');
    this.update();
  }

  chip(tag, i) {
    const e = document.createElement(tag);
    e.className = 'chip';
    e.dataset.option = String(i);
    e.style.background = this.colourOf(i);
    e.textContent = this.labelOf(i);
    return e;
  }

  // The answer as it stands: option indices best first, or null while incomplete.
  answer() {
    if (!this.query) return null;
    if (this.query.answer_model === 'ranking') {
      const order = [...this.el.ranking.children].map((c) => Number(c.dataset.option));
      return order.length === this.query.num_options ? order : null;
    }
    return this.picked === null ? null : [this.picked];
  }

  rank(i) {
    if (this.locked()) return;
    const chip = this.el.pool.querySelector(`[data-option="${i}"]`);
    if (chip) this.el.ranking.append(chip);
    this.update();
  }

  pick(i) {
    if (this.locked() || i >= this.query.num_options) return;
    if (i < 0 && !(this.weak && i === kAboutTheSame)) return;
    this.picked = i;
    this.update();
  }

  undo() {
    if (this.locked()) return;
    if (this.query.answer_model === 'ranking') {
      const last = this.el.ranking.lastElementChild;
      if (last) this.el.pool.append(last);
    } else {
      this.picked = null;
    }
    this.update();
  }

  reset() {
    if (this.locked() || !this.query) return;
    const chips = [...this.el.pool.children, ...this.el.ranking.children]
      .sort((a, b) => Number(a.dataset.option) - Number(b.dataset.option));
    this.el.pool.replaceChildren(...chips);
    this.picked = null;
    this.update();
  }

  locked() { return !this.query || this.sending || this.recorded !== null; }

  // What the server says about this query's answer (null: none yet).
  setRecorded(record) {
    if (!this.query || (record && record.query_id !== this.query.query_id)) return;
    this.recorded = record;
    if (record) {
      this.sending = false;
      // Show the answer that was given, wherever it came from.
      if (this.query.answer_model === 'ranking') {
        const byOption = new Map([...this.el.pool.children, ...this.el.ranking.children].map((c) => [Number(c.dataset.option), c]));
        this.el.ranking.replaceChildren(...record.answer.map((i) => byOption.get(i)).filter(Boolean));
        this.el.pool.replaceChildren(...[...byOption.values()].filter((c) => !record.answer.includes(Number(c.dataset.option))));
      } else {
        this.picked = record.answer[0];
      }
      const text = {
        sending: 'Sending… (waiting for the coordinator to store it)',
        saved: 'Saved ✓',
        refused: `Refused: ${record.message}`,
      }[record.status] || record.status;
      this.setStatus(text, record.status === 'saved' ? 'saved' : record.status === 'refused' ? 'error' : '');
    }
    this.update();
  }

  setStatus(text, kind) {
    this.el.status.textContent = text;
    this.el.status.className = kind;
    this.el.panel.dataset.answerStatus = this.recorded ? this.recorded.status : (this.sending ? 'posting' : 'open');
  }

  update() {
    const q = this.query;
    if (!q) return;
    const a = this.answer();
    const ranking = q.answer_model === 'ranking';
    for (const s of this.sortables) s.option('disabled', this.locked());
    for (const b of this.el.pickUi.children) {
      b.setAttribute('aria-pressed', String(Number(b.dataset.option) === this.picked));
      b.disabled = this.locked() && Number(b.dataset.option) !== this.picked;
    }
    this.el.send.disabled = this.locked() || a === null;
    this.el.reset.disabled = this.locked();
    this.el.panel.classList.toggle('answered', this.recorded !== null);
    if (this.recorded) {
      this.el.instructions.textContent = 'This query is answered.';
    } else if (ranking) {
      const left = q.num_options - this.el.ranking.children.length;
      this.el.instructions.textContent = left > 0
        ? `Drag the options into your ranking, best first, or type their numbers (${left} left to rank). Enter sends.`
        : 'Your ranking is complete: press Enter or Send answer. Drag to reorder.';
    } else {
      const same = this.weak ? ', or About the same (S) if you cannot tell them apart' : '';
      this.el.instructions.textContent = a === null
        ? `Click the best option or type its number${same}. Enter sends.`
        : a[0] === kAboutTheSame ? 'You said they are about the same: press Enter or Send answer.'
          : `You picked ${this.labelOf(a[0])}: press Enter or Send answer.`;
    }
    this.el.panel.dataset.complete = String(a !== null);
  }

  async send() {
    const a = this.answer();
    if (this.locked() || a === null) {
      if (!this.locked()) this.setStatus(this.query.answer_model === 'ranking' ? 'Rank every option first.' : 'Pick one option first.', 'error');
      return;
    }
    this.sending = true;
    this.setStatus('Sending…', '');
    this.update();
    try {
      const reply = await this.onSend(a);
      if (!reply.ok) {
        this.sending = false;
        this.setStatus(reply.error || 'The server refused the answer.', 'error');
        if (reply.recorded) this.setRecorded(reply.recorded);
      } else if (!this.recorded) {
        this.setRecorded(reply.recorded);
      }
    } catch (e) {
      this.sending = false;
      this.setStatus(`Not sent: ${e.message}`, 'error');
    }
    this.update();
  }

  // Keyboard: returns true when the key was the panel's.
  handleKey(e) {
    if (!this.query) return false;
    if (/^[1-9]$/.test(e.key)) {
      const i = Number(e.key) - 1;
      if (i >= this.query.num_options) return true;
      if (this.query.answer_model === 'ranking') this.rank(i);
      else this.pick(i);
      return true;
    }
    if ((e.key === 's' || e.key === 'S') && this.weak) { this.pick(kAboutTheSame); return true; }
    if (e.key === 'Enter') { this.send(); return true; }
    if (e.key === 'Backspace') { this.undo(); return true; }
    if (e.key === 'Escape') { this.reset(); return true; }
    return false;
  }
}
