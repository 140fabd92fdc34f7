// The web interface in a real browser: headless Chromium (Debian's) driven by playwright-core,
// against a real session (scripts/launch.sh --interface web: coordinator and worker over real LCM
// in a private network namespace, dempref-web's page on this namespace's 127.0.0.1).
//
//   node page_test.mjs demonstrate|demonstrate-lander|demonstrate-fetch|driver|lander|fetch|token|measure [--queries N] [--domain D]
//
// Every wait is on an event (a page selector, a process's line or exit); screenshots of each
// domain's query view go to $DEMPREF_WEB_ARTEFACTS and are checked to be non-blank. Prints the
// timings it saw (query_t published -> every option drawn; Fetch's frame rate) as JSON lines.

import { spawn } from 'node:child_process';
import fs from 'node:fs';
import { createRequire } from 'node:module';
import os from 'node:os';
import path from 'node:path';

const source = process.env.DEMPREF_SOURCE_DIR;
const build = process.env.DEMPREF_BUILD_DIR;
const artefacts = process.env.DEMPREF_WEB_ARTEFACTS || path.join(build || '.', 'web-artefacts');
if (!source || !build) {
  console.error('page_test: set DEMPREF_SOURCE_DIR and DEMPREF_BUILD_DIR');
  process.exit(2);
}
const require = createRequire(path.join(source, 'interface/web/package.json'));
const { chromium } = require('playwright-core');

const kind = process.argv[2];
const queriesFlag = process.argv.indexOf('--queries');
const kQueries = queriesFlag > 0 ? Number(process.argv[queriesFlag + 1]) : null;
const kFirstQueryMs = 180_000;  // a session's demonstration and first query, on a loaded 2-core machine
const kStepMs = 90_000;

let failures = 0;
function check(ok, what) {
  if (ok) {
    console.log(`ok: ${what}`);
  } else {
    failures += 1;
    console.log(`FAILED: ${what}`);
  }
}
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

// ---- processes ---------------------------------------------------------------------------------

// Each command leads its own process group (a launcher with its workers, coordinator and
// dempref-web), so that a case that fails stops all it started, not just the launcher.
const children = [];
const running = () => children.filter((c) => c.exitCode === null && c.signalCode === null);
const signalGroup = (c, signal) => { try { process.kill(-c.pid, signal); } catch { /* gone */ } };
process.on('exit', () => { for (const c of running()) signalGroup(c, 'SIGKILL'); });
// TERM to every group still running, KILL to what is left after `graceMs`.
async function stopChildren(graceMs = 30_000) {
  const left = running();
  for (const c of left) signalGroup(c, 'SIGTERM');
  const exited = left.map((c) => new Promise((resolve) => {
    if (c.exitCode !== null || c.signalCode !== null) resolve();
    else c.once('exit', resolve);
  }));
  let timer;
  const late = new Promise((resolve) => { timer = setTimeout(resolve, graceMs); });
  await Promise.race([Promise.all(exited), late]);
  clearTimeout(timer);
  for (const c of running()) {
    console.log(`page_test: pid ${c.pid} did not stop on SIGTERM within ${graceMs} ms: killed`);
    signalGroup(c, 'SIGKILL');
  }
}

// Starts a command, collects its output, and resolves `line(re)` when a line matches.
function start(command, args, name) {
  // From the source folder: the configs name their files relative to it.
  const child = spawn(command, args, { cwd: source, stdio: ['ignore', 'pipe', 'pipe'], detached: true });
  children.push(child);
  const log = fs.createWriteStream(path.join(artefacts, `${name}.log`));
  const waiters = [];
  let text = '';
  const onData = (chunk) => {
    log.write(chunk);
    text += chunk.toString();
    for (const w of [...waiters]) {
      const m = text.match(w.re);
      if (m) {
        waiters.splice(waiters.indexOf(w), 1);
        w.resolve(m);
      }
    }
  };
  child.stdout.on('data', onData);
  child.stderr.on('data', onData);
  const exited = new Promise((resolve) => child.on('exit', (code, signal) => resolve(code ?? signal)));
  exited.then((code) => { for (const w of waiters) w.reject(new Error(`${name} exited (${code}) before printing ${w.re}`)); });
  return {
    child,
    exited,
    line: (re) => new Promise((resolve, reject) => {
      const m = text.match(re);
      if (m) resolve(m);
      else waiters.push({ re, resolve, reject });
    }),
    output: () => text,
  };
}

// The sessions' folders (logs, results): removed when the case passes, kept (and named) if not.
const outs = [];

// A whole session through the launcher, with dempref-web on any free port.
async function session(name, coordinatorArgs, { launcher = [], web = '' } = {}) {
  const out = fs.mkdtempSync(path.join(os.tmpdir(), `dempref-web-${name}-`));
  outs.push(out);
  const launch = start('bash', [path.join(source, 'scripts/launch.sh'), '--build', build, '--workers', '1',
    '--interface', 'web', '--web-args', `--listen 127.0.0.1:0 ${web}`, '--out', out, ...launcher, '--', ...coordinatorArgs], `${name}-launch`);
  const [, url] = await launch.line(/launch\.sh: open (\S+) in a browser/);
  return { url, out, launch };
}

// ---- the browser -------------------------------------------------------------------------------

async function browser() {
  return chromium.launch({
    executablePath: process.env.DEMPREF_CHROMIUM || '/usr/bin/chromium',
    // This machine's network is closed: without these Chromium's own connections are refused
    // many at a time (and the sandbox needs privileges a root test run does not give it).
    args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--disable-sync', '--no-first-run', '--disable-quic'],
  });
}

async function openPage(context, url) {
  const page = await context.newPage();
  page.on('pageerror', (e) => check(false, `no script error on the page (${e.message})`));
  page.on('console', (m) => { if (m.type() === 'error') console.log(`page console: ${m.text()}`); });
  await page.goto(url);
  return page;
}

// The query id the page has drawn, once it has drawn one other than `not`.
async function drawnQuery(page, not = null) {
  await page.waitForFunction((n) => document.body.dataset.drawn !== undefined && document.body.dataset.drawn !== n,
    not === null ? null : String(not), { timeout: not === null ? kFirstQueryMs : kStepMs });
  return Number(await page.evaluate(() => document.body.dataset.drawn));
}

// Waits until the page's state says the answer to query q is saved (the coordinator acknowledged
// it); returns that record. The page may already show the next query by then.
async function saved(page, q) {
  await page.waitForFunction((id) => (window.dempref.state?.answers || []).some((r) => r.query_id === id && r.status === 'saved'),
    q, { timeout: kStepMs });
  return page.evaluate((id) => window.dempref.state.answers.find((r) => r.query_id === id), q);
}

// Screenshot of the views, kept; non-blank means a real spread of colours, measured in the page
// itself (the PNG decoded by the browser onto a canvas).
async function screenshot(page, name, selector = '#views') {
  const file = path.join(artefacts, `${name}.png`);
  const png = await page.locator(selector).screenshot({ path: file, timeout: kStepMs });
  const stats = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    const d = ctx.getImageData(0, 0, c.width, c.height).data;
    let sum = 0;
    let sum2 = 0;
    const colours = new Set();
    for (let i = 0; i < d.length; i += 4) {
      const y = 0.299 * d[i] + 0.587 * d[i + 1] + 0.114 * d[i + 2];
      sum += y;
      sum2 += y * y;
      colours.add(((d[i] >> 4) << 8) | ((d[i + 1] >> 4) << 4) | (d[i + 2] >> 4));
    }
    const n = d.length / 4;
    return { width: c.width, height: c.height, luminance_sd: Math.sqrt(sum2 / n - (sum / n) ** 2), colours: colours.size };
  }, png.toString('base64'));
  console.log(JSON.stringify({ screenshot: file, ...stats }));
  check(stats.width > 600 && stats.luminance_sd > 15 && stats.colours > 40, `${name}.png is not blank (${JSON.stringify(stats)})`);
}

// Drags the chip of option i onto the end of the ranking with the mouse, in small steps, as a
// person does (SortableJS runs on mouse events here: forceFallback).
async function dragToRanking(page, i) {
  const chip = await page.locator(`#pool [data-option="${i}"]`).boundingBox();
  const list = await page.locator('#ranking').boundingBox();
  const x0 = chip.x + chip.width / 2;
  const y0 = chip.y + chip.height / 2;
  const x1 = list.x + list.width - 30;
  const y1 = list.y + list.height / 2;
  // Up out of the lists, across, then down into the ranking's free end: a straight line would pass
  // over the chips ranked already, and SortableJS may insert where the pointer crossed them.
  const yAbove = Math.min(chip.y, list.y) - 40;
  const path = [[x0, yAbove], [x1, yAbove], [x1, y1]];
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  let [x, y] = [x0, y0];
  for (const [xt, yt] of path) {
    for (let k = 1; k <= 8; ++k) await page.mouse.move(x + ((xt - x) * k) / 8, y + ((yt - y) * k) / 8);
    [x, y] = [xt, yt];
  }
  // Hold the button until SortableJS has moved the chip into the ranking: it places it on the
  // pointer moves it handles, which a loaded machine may handle after a quick mouseup (the chip was
  // then dropped nowhere). Small moves inside the free end until that event, bounded by the step.
  const placed = `#ranking [data-option="${i}"]`;
  for (let k = 0, t0 = Date.now(); (await page.locator(placed).count()) === 0; ++k) {
    if (Date.now() - t0 > kStepMs) throw new Error(`drag of option ${i}: never reached the ranking`);
    await page.mouse.move(x1 + (k % 2 ? 2 : -2), y1);
    await page.waitForSelector(placed, { timeout: 100 }).catch(() => {});
  }
  await page.mouse.up();
  // SortableJS animates the drop (120 ms: an inline transform on the chips it moved, its `animated`
  // timer on each). A next drag that starts before it ends is placed against chips still moving, so
  // wait for the event, not a time: every chip where the layout puts it.
  await page.waitForFunction(() => document.getAnimations().length === 0 &&
    [...document.querySelectorAll('.chips .chip')].every((c) => !c.animated && c.style.transform === ''),
    null, { timeout: kStepMs });
}

const ranking = (page) => page.$$eval('#ranking .chip', (chips) => chips.map((c) => Number(c.dataset.option)));

async function postAnswer(page, body) {
  return page.evaluate(async (b) => {
    const r = await fetch('/api/answer', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(b) });
    return { status: r.status, body: await r.json() };
  }, body);
}

function timings(pages) {
  return Promise.all(pages.map((p) => p.evaluate(() => window.dempref.timings))).then((all) => all.flat());
}

function report(list) {
  for (const t of list) console.log(JSON.stringify({ query_id: t.query_id, published_to_drawn_ms: t.drawn_ms - t.published_ms }));
}

function readResult(out) {
  return JSON.parse(fs.readFileSync(path.join(out, 'coordinator.json'), 'utf8'));
}

function meanMoved(records, k) {
  const a = records[k - 1].mean;
  const b = records[k].mean;
  return Math.hypot(...a.map((x, i) => x - b[i]));
}

// ---- cases -------------------------------------------------------------------------------------

// Driver: invalid answers cannot be sent; reload and a second tab show the same query; a drag
// gives exactly that ranking at the coordinator, the keyboard the next one; one answer per query.
async function driverCase() {
  const queries = kQueries || 2;
  const s = await session('driver', ['--domain', 'driver', '--queries', String(queries), '--samples', '2000',
    '--starts', '2', '--evaluations', '20', '--seed', '3']);
  const b = await browser();
  const context = await b.newContext({ viewport: { width: 1280, height: 900 } });
  const tabA = await openPage(context, s.url);
  const q0 = await drawnQuery(tabA);
  check((await tabA.locator('.view').count()) === 3, 'three options side by side');
  await screenshot(tabA, 'driver-query');
  await tabA.check('input[value="overlay"]');
  await tabA.waitForFunction(() => document.querySelectorAll('.view').length === 1);
  await screenshot(tabA, 'driver-overlay');
  await tabA.check('input[value="side"]');

  // An incomplete ranking cannot be sent: the button is off, Enter only says what is missing.
  await dragToRanking(tabA, 1);
  check(same(await ranking(tabA), [1]), 'a drag puts option 2 first');
  check(await tabA.locator('#send').isDisabled(), 'send is disabled with 1 of 3 ranked');
  await tabA.keyboard.press('Enter');
  await tabA.waitForSelector('#answer-status.error');
  check((await tabA.textContent('#answer-status')).includes('Rank every option'), 'Enter on an incomplete ranking says so');
  // The server refuses what the page would never send.
  const session0 = await tabA.evaluate(() => window.dempref.state.session);
  const bad = await postAnswer(tabA, { session: session0, query_id: q0, answer: [1, 1, 0] });
  check(bad.status === 422 && bad.body.error.includes('invalid answer'), `a repeated option is refused (${bad.status} ${bad.body.error})`);
  const state = await tabA.evaluate(async () => (await fetch('/api/state')).json());
  check(state.answer === null, 'no answer recorded after the refusals');

  // A reload and a second tab mid-query show the same query.
  await tabA.reload();
  check((await drawnQuery(tabA)) === q0, 'the reloaded page shows the same query');
  check(same(await ranking(tabA), []), 'a reload starts the ranking over');
  const tabB = await openPage(context, s.url);
  check((await drawnQuery(tabB)) === q0, 'a second tab shows the same query');

  // Drag all three into 3 > 1 > 2 and send.
  for (const i of [2, 0, 1]) await dragToRanking(tabA, i);
  const dragged = await ranking(tabA);
  check(same(dragged, [2, 0, 1]), `the drags give 3 > 1 > 2 (${dragged})`);
  check(!(await tabA.locator('#send').isDisabled()), 'send is enabled once all are ranked');
  await tabA.click('#send');
  await saved(tabA, q0);
  const seenInB = await saved(tabB, q0);
  check(same(seenInB.answer, [2, 0, 1]), 'the second tab learns the answer given in the first');
  await tabB.waitForFunction((q) => [...document.querySelectorAll('#history li')].some((li) => li.textContent.startsWith(`query ${q}: 3 > 1 > 2 (saved)`)), q0);
  check(true, 'the second tab lists it as saved');
  const again = await postAnswer(tabB, { session: session0, query_id: q0, answer: [0, 1, 2] });
  check(again.status === 409, `a second answer to the query is refused (${again.status} ${again.body.error})`);

  // The next queries by keyboard in the second tab: 1, 3, 2, Enter.
  let previous = q0;
  const typed = [];
  for (let k = 1; k < queries; ++k) {
    const q = await drawnQuery(tabB, previous);
    await tabB.keyboard.press('1');
    await tabB.keyboard.press('3');
    await tabB.keyboard.press('2');
    await tabB.keyboard.press('Enter');
    await saved(tabB, q);
    typed.push([0, 2, 1]);
    previous = q;
  }
  // What the robot has learned: a row per feature and the worker, from the bus.
  await tabB.waitForFunction(() => document.querySelectorAll('#posterior-table tr').length === 5 &&
    document.querySelectorAll('#workers-table tr').length === 2, null, { timeout: kStepMs });
  check(true, 'the learning panel shows the posterior per feature and the worker');
  const download = await tabB.evaluate(async () => {
    const r = await fetch(document.getElementById('download').href);
    return { disposition: r.headers.get('Content-Disposition'), body: await r.json() };
  });
  check(download.disposition.includes('attachment') && same(download.body.queries.map((q) => q.answer), [[2, 0, 1], ...typed]) &&
    download.body.queries.every((q) => q.features.length === 3 && q.status === 'saved') && download.body.feature_names.length === 4,
  'the download holds every answer with its options\' features');
  await tabB.locator('#learning').screenshot({ path: path.join(artefacts, 'driver-learning.png'), timeout: kStepMs });
  await tabB.waitForSelector('body[data-done="true"]', { timeout: kStepMs });
  const code = await s.launch.exited;
  check(code === 0, `the launcher exits 0 (${code})`);
  const result = readResult(s.out);
  const answers = result.records.slice(1).map((r) => r.answer);
  check(same(answers, [[2, 0, 1], ...typed]), `the coordinator stored exactly the answers given (${JSON.stringify(answers)})`);
  check(meanMoved(result.records, 1) > 1e-3, `the posterior mean moved with the first answer (${meanMoved(result.records, 1).toFixed(4)})`);
  check(result.answers.answers_accepted === queries && result.answers.answers_refused === 0,
    `every answer accepted once (${JSON.stringify(result.answers)})`);
  const web = JSON.parse(fs.readFileSync(path.join(s.out, 'web.json'), 'utf8'));
  check(web.answers_sent === queries, `dempref-web sent one answer per query (${web.answers_sent})`);
  report(await timings([tabA, tabB]).catch(() => []));
  await b.close();
}

// Lander, pick-best: click one option, send.
async function landerCase() {
  const s = await session('lander', ['-c', path.join(source, 'configs/lander.json'), '--queries', '2', '--demos', '0',
    '--samples', '2000', '--starts', '2', '--evaluations', '10', '--answer-model', 'pick_best_weak']);
  const b = await browser();
  const page = await openPage(await b.newContext({ viewport: { width: 1280, height: 900 } }), s.url);
  const first = await drawnQuery(page);
  check((await page.locator('#pick-ui .chip').count()) === 4, 'one button per option and About the same');
  await screenshot(page, 'lander-query');
  check(await page.locator('#send').isDisabled(), 'nothing picked: send is disabled');
  await page.click('#pick-ui [data-option="1"]');
  check((await page.getAttribute('#pick-ui [data-option="1"]', 'aria-pressed')) === 'true', 'the clicked option is picked');
  await page.click('#send');
  await saved(page, first);
  // The second query: "about the same" from the keyboard.
  const second = await drawnQuery(page, first);
  await page.keyboard.press('s');
  check((await page.getAttribute('#pick-ui [data-option="-1"]', 'aria-pressed')) === 'true', 'S picks About the same');
  await page.keyboard.press('Enter');
  check(same((await saved(page, second)).answer, [-1]), 'the page sent about the same as -1');
  await page.waitForSelector('body[data-done="true"]', { timeout: kStepMs });
  check((await s.launch.exited) === 0, 'the launcher exits 0');
  const result = readResult(s.out);
  check(same(result.records[1].answer, [1]), `the coordinator stored the pick (${JSON.stringify(result.records[1].answer)})`);
  check(same(result.records[2].answer, [-1]), `the coordinator stored about the same (${JSON.stringify(result.records[2].answer)})`);
  report(await timings([page]));
  await b.close();
}

// Fetch in 3D: the view, its frame rate in software rendering, a ranking typed on the keyboard.
async function fetchCase() {
  const s = await session('fetch', ['-c', path.join(source, 'configs/fetch.json'), '--queries', '1', '--samples', '2000',
    '--starts', '2']);
  const b = await browser();
  const page = await openPage(await b.newContext({ viewport: { width: 1280, height: 900 } }), s.url);
  await drawnQuery(page);
  check((await page.locator('.view canvas').count()) === 3, 'three 3D views');
  await screenshot(page, 'fetch-query');
  // Frames the timeline drew (each renders all three views) over 60 animation frames.
  const fps = await page.evaluate(() => new Promise((resolve) => {
    const f0 = window.dempref.frames;
    const t0 = performance.now();
    let n = 0;
    const tick = () => {
      if (++n < 60) requestAnimationFrame(tick);
      else resolve(((window.dempref.frames - f0) * 1000) / (performance.now() - t0));
    };
    requestAnimationFrame(tick);
  }));
  console.log(JSON.stringify({ fetch_frames_per_second: fps, views: 3 }));
  await page.check('input[value="overlay"]');
  await page.waitForFunction(() => document.querySelectorAll('.view').length === 1);
  await screenshot(page, 'fetch-overlay');
  for (const key of ['3', '1', '2', 'Enter']) await page.keyboard.press(key);
  await saved(page, await drawnQuery(page));
  await page.waitForSelector('body[data-done="true"]', { timeout: kStepMs });
  check((await s.launch.exited) === 0, 'the launcher exits 0');
  const result = readResult(s.out);
  check(same(result.records[1].answer, [2, 0, 1]), `the coordinator stored the typed ranking (${JSON.stringify(result.records[1].answer)})`);
  report(await timings([page]));
  await b.close();
}

// The access token: refused when missing or wrong, on the page and on the API; the right one works
// for the page, its module imports (by the cookie it sets) and its event stream.
async function tokenCase() {
  const web = start(path.join(build, 'interface/dempref-web'),
    ['--url', 'memq://', '--listen', '127.0.0.1:0', '--require-token', '--assets', path.join(source, 'interface/web')], 'token-web');
  const [, url] = await web.line(/dempref-web: open (\S+)/);
  const token = new URL(url).searchParams.get('token');
  check(/^[0-9a-f]{32}$/.test(token), 'the URL carries a 32-digit token');
  const b = await browser();
  const good = await openPage(await b.newContext(), url);
  await good.waitForSelector('body[data-connected="true"]', { timeout: kStepMs });
  check(true, 'with the token the page loads its modules and opens its event stream');
  const api = await good.evaluate(async () => (await fetch('/api/state')).status);
  check(api === 200, 'the API answers the page that has the token');
  const strangers = await b.newContext();
  const stranger = await strangers.newPage();
  const base = url.replace(/\?.*$/, '');
  for (const [what, target] of [['no token', base], ['a wrong token', `${base}?token=${'0'.repeat(32)}`],
    ['a wrong token on the API', `${base}api/state?token=${token.replace(/.$/, (c) => (c === '0' ? '1' : '0'))}`]]) {
    const r = await stranger.goto(target);
    check(r.status() === 403, `${what} gets 403 (${r.status()})`);
  }
  await b.close();
  web.child.kill('SIGTERM');
  check((await web.exited) === 0, 'dempref-web stops cleanly on SIGTERM');
}

// The measurement (not a test: no timing is asserted): one page in the foreground answers every
// query by keyboard the moment it is drawn; prints p50/p95 of query_t published -> all options
// drawn over every query but the first (the page opened after that one was published).
//   node page_test.mjs measure --queries 20 [--domain fetch]
async function measureCase() {
  const queries = kQueries || 20;
  const domainFlag = process.argv.indexOf('--domain');
  const domain = domainFlag > 0 ? process.argv[domainFlag + 1] : 'driver';
  const args = domain === 'driver'
    ? ['--domain', 'driver', '--evaluations', '20']
    : ['-c', path.join(source, `configs/${domain}.json`), '--demos', '0'];
  const s = await session(`measure-${domain}`, [...args, '--queries', String(queries), '--samples', '2000', '--starts', '2']);
  const b = await browser();
  const page = await openPage(await b.newContext({ viewport: { width: 1280, height: 900 } }), s.url);
  let previous = null;
  for (let k = 0; k < queries; ++k) {
    const q = await drawnQuery(page, previous);
    const n = await page.evaluate(() => window.dempref.state.query.num_options);
    for (let i = 1; i <= n; ++i) await page.keyboard.press(String(i));
    await page.keyboard.press('Enter');
    await saved(page, q);
    previous = q;
  }
  const seen = (await timings([page])).slice(1);
  const percentiles = (values) => {
    const v = [...values].sort((x, y) => x - y);
    const at = (p) => Math.round(v[Math.min(v.length - 1, Math.floor(p * v.length))]);
    return { p50_ms: at(0.5), p95_ms: at(0.95) };
  };
  console.log(JSON.stringify({
    domain,
    queries: seen.length,
    published_to_drawn: percentiles(seen.map((t) => t.drawn_ms - t.published_ms)),
    // the parts: LCM to dempref-web; its rollouts and geometry; to the page (event, GET, parse);
    // building and drawing the views
    published_to_received: percentiles(seen.map((t) => t.received_ms - t.published_ms)),
    received_to_ready: percentiles(seen.map((t) => t.ready_ms - t.received_ms)),
    ready_to_fetched: percentiles(seen.map((t) => t.fetched_ms - t.ready_ms)),
    fetched_to_drawn: percentiles(seen.map((t) => t.drawn_ms - t.fetched_ms)),
  }));
  check((await s.launch.exited) === 0, 'the launcher exits 0');
  await b.close();
}

// A person's demonstration on Driver by keyboard, before the queries: bad teleop input is refused;
// a take follows the keys held; a retry; a kept take and one finished after its page closed are on
// disk; the session starts from the kept one, whose features the domain recomputes from the
// recorded controls; at the end, what the robot does now beside it, and the download holds it.
async function demonstrateCase() {
  const s = await session('demonstrate', ['--domain', 'driver', '--queries', '1', '--samples', '2000',
    '--starts', '2', '--evaluations', '20', '--seed', '5'], { launcher: ['--demonstrate'], web: '--linger 10' });
  const b = await browser();
  const context = await b.newContext({ viewport: { width: 1280, height: 900 } });
  let page = await openPage(context, s.url);
  await page.waitForSelector('body[data-demo="ready"]', { timeout: kStepMs });
  const post = (url, body) => page.evaluate(async ([u, x]) => {
    const r = await fetch(u, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: typeof x === 'string' ? x : JSON.stringify(x) });
    return { status: r.status, body: await r.json() };
  }, [url, body]);
  const demoState = () => page.evaluate(() => window.dempref.demo);
  // Each finished take the page has been told of.
  const finishedTake = (p, take) => p.waitForFunction((t) => (window.dempref.demo?.takes || []).some((x) => x.take === t && x.finished) && !window.dempref.demo.recording,
    take, { timeout: kStepMs });
  const frameReached = (p, n) => p.waitForFunction((k) => window.dempref.demo?.recording && window.dempref.demo.frame >= k, n, { timeout: kStepMs });

  // Bad teleop input: none recording, malformed, out of range, unknown keys.
  const idle = await post('/api/demo/input', { take: 1, input: [0, 0] });
  check(idle.status === 409 && idle.body.error.includes('not recording'), `input with no take is refused (${idle.body.error})`);
  await page.keyboard.press('Enter');
  await page.waitForSelector('body[data-demo="recording"]', { timeout: kStepMs });
  const take1 = (await demoState()).take;
  for (const [body, status, words] of [
    ['{"take": 1, "input": [0', 400, 'malformed JSON'],
    [{ take: take1, input: [5, 0] }, 422, '"input"[0] is 5'],
    [{ take: take1, input: [0] }, 422, 'array of 2 numbers'],
    [{ take: take1, input: [0, 0], turbo: true }, 400, 'unknown field "turbo"'],
  ]) {
    const r = await post('/api/demo/input', body);
    check(r.status === status && r.body.error.includes(words), `bad teleop input gets ${status} naming it (${r.status} ${r.body.error})`);
  }
  // Take 1: straight on, then steer left from about step 10 to 25.
  await frameReached(page, 10);
  await page.keyboard.down('ArrowLeft');
  await frameReached(page, 25);
  await screenshot(page, 'driver-demonstration', '#demo');
  await page.keyboard.up('ArrowLeft');
  await finishedTake(page, take1);
  const first = (await demoState()).takes.find((t) => t.take === take1);
  const steered = first.controls.filter((x, k) => k % 2 === 0 && x === 1).length;
  check(steered >= 5 && first.controls.every((x, k) => (k % 2 === 0 ? x === 0 || x === 1 : x === 0)),
    `take 1 holds what the keys asked for (${steered} steps steering left)`);

  // A retry: take 2, speeding up the whole time.
  await page.keyboard.press('Enter');
  await page.waitForFunction((t) => window.dempref.demo.recording && window.dempref.demo.take !== t, take1, { timeout: kStepMs });
  const take2 = (await demoState()).take;
  await page.keyboard.down('ArrowUp');
  await finishedTake(page, take2);
  await page.keyboard.up('ArrowUp');
  let d = await demoState();
  const second = d.takes.find((t) => t.take === take2);
  const fast = second.controls.filter((x, k) => k % 2 === 1 && x === 1).length;
  check(take2 !== take1 && fast >= 40 && !same(second.features, first.features), `the retry is a take of its own (${fast} of 50 steps speeding up)`);
  const rate = { frames: second.frames, seconds: second.seconds, steps_per_second: second.frames / second.seconds, control_rate_hz: 1 / d.frame_seconds };
  console.log(JSON.stringify({ teleop: rate }));
  await page.click('#demo-keep');
  await page.waitForFunction(() => window.dempref.demo.kept === 1);
  await page.waitForSelector('#demo-status.saved');
  check(true, 'take 2 is kept');

  // Take 3, and the page closes while it records: the server finishes and keeps it on disk.
  await page.keyboard.press('Enter');
  await page.waitForFunction((t) => window.dempref.demo.recording && window.dempref.demo.take !== t, take2, { timeout: kStepMs });
  const take3 = (await demoState()).take;
  await page.keyboard.down('ArrowRight');
  await frameReached(page, 5);
  const latencies = await page.evaluate(() => window.dempref.demoLatencies.map((x) => x.ms));
  await page.close();
  page = await openPage(context, s.url);
  await finishedTake(page, take3);
  d = await demoState();
  check(d.kept === 1 && d.takes.find((t) => t.take === take2).kept, 'a new page shows the kept take');
  const takesFile = JSON.parse(fs.readFileSync(path.join(s.out, 'demonstrations.json.takes.json'), 'utf8'));
  check(same(takesFile.takes.map((t) => t.take), [take1, take2, take3]), `every take is on disk, the one whose page closed too (${takesFile.takes.map((t) => t.take)})`);
  const demos = JSON.parse(fs.readFileSync(path.join(s.out, 'demonstrations.json'), 'utf8'));
  check(demos.domain === 'driver' && demos.demonstrations.length === 1 && same(demos.demonstrations[0].controls, second.controls),
    'the demonstrations file holds the kept take');

  // The features the session starts from are the domain's own recomputation of the controls.
  const evaluated = path.join(s.out, 'evaluated.json');
  fs.writeFileSync(path.join(s.out, 'evaluate.json'), JSON.stringify({ domain: 'driver', domain_options: demos.domain_options, controls: demos.demonstrations[0].controls }));
  const evaluate = start(path.join(build, 'tools/dempref'), ['evaluate', '-i', path.join(s.out, 'evaluate.json'), '-o', evaluated], 'demonstrate-evaluate');
  check((await evaluate.exited) === 0, 'dempref evaluate runs');
  const recomputed = JSON.parse(fs.readFileSync(evaluated, 'utf8')).features;
  const error = Math.max(...recomputed.map((x, k) => Math.abs(x - demos.demonstrations[0].features[k])));
  check(error <= 1e-9 * Math.max(1, ...recomputed.map(Math.abs)), `the demonstration's features are the domain's recomputation (max difference ${error})`);

  // Start learning: the coordinator starts from the file.
  await page.click('#demo-finish');
  const q = await drawnQuery(page);
  await screenshot(page, 'driver-query-after-demonstration');
  for (const key of ['1', '2', '3', 'Enter']) await page.keyboard.press(key);
  await saved(page, q);
  await page.waitForSelector('body[data-final="drawn"]', { timeout: kStepMs });
  await screenshot(page, 'driver-final', '#final');
  const download = await page.evaluate(async () => (await fetch('/api/result')).json());
  check(download.demonstrations.length === 1 && same(download.demonstrations[0].features, demos.demonstrations[0].features) &&
    download.robot_now && download.robot_now.features.length === 4 && download.queries.length === 1,
  'the download holds the demonstration, the answer and what the robot does now');
  const code = await s.launch.exited;
  check(code === 0, `the launcher exits 0 (${code})`);
  const result = readResult(s.out);
  check(result.options.demonstrations_path === path.join(s.out, 'demonstrations.json') && result.completed,
    `the coordinator's session started from the demonstrations file (${result.options.demonstrations_path})`);
  const learned = result.records[result.records.length - 1];
  check(download.robot_now.posterior_version === learned.iteration && same(download.robot_now.weights, learned.mean),
    `what the robot does now is best under the mean after the last answer (version ${download.robot_now.posterior_version})`);
  const sorted = [...latencies].sort((x, y) => x - y);
  const at = (p) => sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
  console.log(JSON.stringify({ teleop_event_latency_ms: { events: sorted.length, p50: at(0.5), p95: at(0.95) } }));
  await b.close();
}

// Lander by keyboard (a chunk takes the keys held when it starts) and Fetch by its chunk editor
// (each edit rolled out for the preview): a demonstration kept, the session started from it.
async function demonstrateOtherCase(domain) {
  // Fetch keeps its config's budget (pooled screening, no local step).
  const budget = domain === 'fetch' ? [] : ['--evaluations', '10'];
  const s = await session(`demonstrate-${domain}`, ['-c', path.join(source, `configs/${domain}.json`), '--queries', '1',
    '--samples', '2000', '--starts', '2', ...budget], {
    launcher: ['--demonstrate'],
    // Fetch's search for what the robot does now costs 36 rollouts an evaluation: the test checks
    // that it is shown, not how good it is.
    web: domain === 'fetch' ? '--linger 10 --robot-starts 1 --robot-evaluations 3' : '--linger 10',
  });
  const b = await browser();
  const page = await openPage(await b.newContext({ viewport: { width: 1280, height: 900 } }), s.url);
  await page.waitForSelector('body[data-demo="ready"]', { timeout: kStepMs });
  let take;
  if (domain === 'lander') {
    // The main engine held from before the take starts: the page sends it with the take's first
    // event, so every chunk after the first fires it (a loaded machine may step the first at once).
    await page.keyboard.down('ArrowUp');
    await page.keyboard.press('Enter');
    await page.waitForSelector('body[data-demo="recording"]', { timeout: kStepMs });
    take = await page.evaluate(() => window.dempref.demo.take);
    await page.waitForFunction((t) => window.dempref.demo.takes.some((x) => x.take === t && x.finished), take, { timeout: kStepMs });
    await page.keyboard.up('ArrowUp');
    await screenshot(page, 'lander-demonstration', '#demo');
    const controls = (await page.evaluate(() => window.dempref.demo)).takes.find((x) => x.take === take).controls;
    const fired = controls.filter((x, k) => k % 2 === 0 && x === 1).length;
    check(fired >= 2 && controls.every((x, k) => (k % 2 === 0 ? x === 1 || x === -1 : x === 0)), `the lander's chunks hold the keys held (${fired} chunks with the main engine)`);
  } else {
    // Chunk 1's "move z" slider to the top: the preview is the server's rollout of it.
    const before = await page.evaluate(() => window.dempref.demo.viewer_version);
    const slider = page.locator('#demo-chunks input[data-index="2"]');
    await slider.focus();
    await page.keyboard.press('End');
    await page.waitForFunction((v) => window.dempref.demo.viewer_version > v && window.dempref.demo.takes.at(-1).controls[2] === 1, before, { timeout: kStepMs });
    await page.waitForFunction(() => document.body.dataset.demoDrawn === `${window.dempref.demo.take}:${window.dempref.demo.viewer_version}`, null, { timeout: kStepMs });
    await screenshot(page, 'fetch-demonstration', '#demo');
    take = await page.evaluate(() => window.dempref.demo.take);
    check(true, 'a slider edit is rolled out and drawn');
  }
  await page.click('#demo-keep');
  await page.waitForFunction(() => window.dempref.demo.kept === 1);
  const demos = JSON.parse(fs.readFileSync(path.join(s.out, 'demonstrations.json'), 'utf8'));
  check(demos.domain === domain && demos.demonstrations.length === 1, `the ${domain} demonstration is saved`);
  await page.click('#demo-finish');
  await drawnQuery(page);
  const n = await page.evaluate(() => window.dempref.state.query.num_options);
  const model = await page.evaluate(() => window.dempref.state.query.answer_model);
  for (let i = 1; i <= (model === 'ranking' ? n : 1); ++i) await page.keyboard.press(String(i));
  await page.keyboard.press('Enter');
  await page.waitForSelector('body[data-final="drawn"]', { timeout: kFirstQueryMs });
  await screenshot(page, `${domain}-final`, '#final');
  check((await s.launch.exited) === 0, 'the launcher exits 0');
  const result = readResult(s.out);
  check(result.options.demonstrations_path === path.join(s.out, 'demonstrations.json'), 'the session started from the demonstrations file');
  await b.close();
}

// ---- main --------------------------------------------------------------------------------------

const cases = { demonstrate: demonstrateCase, 'demonstrate-lander': () => demonstrateOtherCase('lander'),
  'demonstrate-fetch': () => demonstrateOtherCase('fetch'), driver: driverCase, lander: landerCase, fetch: fetchCase, token: tokenCase, measure: measureCase };
if (!cases[kind]) {
  console.error(`page_test: unknown case "${kind}" (${Object.keys(cases).join(', ')})`);
  process.exit(2);
}
fs.mkdirSync(artefacts, { recursive: true });
try {
  await cases[kind]();
} catch (e) {
  failures += 1;
  console.log(`FAILED: ${e.stack || e}`);
}
await stopChildren();
for (const out of outs) {
  if (failures === 0) fs.rmSync(out, { recursive: true, force: true });
  else console.log(`the session's logs and result: ${out}`);
}
console.log(`${failures === 0 ? 1 : 0} passed, ${failures === 0 ? 0 : 1} failed`);
process.exit(failures === 0 ? 0 : 1);
