#!/usr/bin/python3
"""dempref reproduce: the paper's three simulation experiments, with figures.

Runs every condition of the main experiment (0, 1, 3 demonstrations; plus 1 demonstration and a noisy
person), the update-function experiment (3 and 5 options, ranking vs pick-best) and the iterated-
correction experiment (worst and best of N random-weight demonstrations, IC on vs off), each for this
project's query objective (information gain) and the paper's (volume removal, with the min(1, exp)
pair update in the main experiment), one `dempref simulate` process per seed, as many at once as
there are cores. Every run's result is written atomically, so an interrupted reproduction resumes
where it stopped. Writes, under --out: csv/ (m per query per seed, one file per condition),
figures/ (one PNG per experiment), report.md, and checks that every file is there and well-formed.
Started by `dempref reproduce` (which passes --dempref); docs/reproduce.md says more.
"""

import argparse
import concurrent.futures
import csv
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "configs")

# Methods side by side: (key, label). The objective; the update is the condition's, except that the
# paper's main experiment used the min(1, exp) pair approximation (approx_pair) where this project
# uses the exact pairwise likelihood (ranking of 2 = pick-best of 2).
METHODS = [
    ("information_gain", "information gain (this project)"),
    ("volume_removal", "volume removal (paper)"),
]

# seaborn 0.9's default "deep" palette: the reference's notebooks drew with seaborn.lineplot's
# default colours, one per condition in the order below.
PAPER_COLOURS = ["#4C72B0", "#DD8452", "#55A868", "#C44E52", "#8172B3", "#937860"]

EXPERIMENTS = [
    ("main", "Main experiment: initialising with demonstrations (2 options, no IC)"),
    ("update", "Update functions: ranking vs pick-best (no demonstration, no IC)"),
    ("ic", "Iterated correction: worst and best demonstration (ranking)"),
]

DOMAIN_LABELS = {"driver": "Driver", "lander": "Lunar Lander", "fetch": "Fetch Reach"}
# Relative cost of one query per domain (measured, docs/reproduce.md): the longest runs start first.
# Relative CPU time of a query (docs/reproduce.md's estimate): the longest runs go first, and a
# domain not measured yet is estimated from the measured ones with these ratios.
DOMAIN_COST = {"fetch": 20.0, "lander": 5.0, "driver": 1.0}


class Condition:
    def __init__(self, experiment, domain, key, label, session, prep=None):
        self.experiment, self.domain, self.key, self.label = experiment, domain, key, label
        self.session = session  # session JSON keys of this condition (over the domain's config)
        self.prep = prep  # name of the prepared demonstration file the session loads, or None

    def name(self):
        return "%s-%s-%s" % (self.experiment, self.domain, self.key)


def conditions():
    out = []
    for domain in ["driver", "lander", "fetch"]:
        for demos in [0, 1, 3]:
            session = {"num_options": 2, "iterated_correction": False, "num_demonstrations": demos}
            prep = None
            if domain == "fetch" and demos > 0:
                prep = "fetch-stored-x%d" % demos  # the reference's stored Fetch demonstration
            label = "%d demonstration%s" % (demos, "" if demos == 1 else "s")
            out.append(Condition("main", domain, "demos%d" % demos, label, session, prep))
        noisy = {"num_options": 2, "iterated_correction": False, "num_demonstrations": 1,
                 "human": "noisy"}
        out.append(Condition("main", domain, "demos1-noisy", "1 demonstration, noisy person", noisy,
                             "fetch-stored-x1" if domain == "fetch" else None))
    for domain in ["driver", "lander"]:
        for options in [3, 5]:
            for model, name in [("pick_best", "pick-best (Pref)"), ("ranking", "ranking (Rank)")]:
                session = {"num_options": options, "answer_model": model,
                           "iterated_correction": False, "num_demonstrations": 0}
                out.append(Condition("update", domain, "options%d-%s" % (options, model),
                                     "%d options, %s" % (options, name), session))
    for domain in ["driver", "lander"]:
        for quality in ["worst", "best"]:
            for ic in [False, True]:
                session = {"num_options": 3 if ic else 2, "answer_model": "ranking",
                           "iterated_correction": ic}
                label = "%s demonstration, %s" % (quality, "IC (3 options)" if ic else
                                                  "no IC (2 options)")
                out.append(Condition("ic", domain, "%s-%s" % (quality, "ic" if ic else "noic"),
                                     label, session, "%s-%s" % (domain, quality)))
    return out


def settings_of(args):
    """What decides the runs' results: a folder holds one setting, checked on resume."""
    if args.quick:
        return {"quick": True, "seeds": args.seeds or 2, "queries": args.queries or 4,
                "samples": args.samples or 1000, "burn_in": 1000, "random_demonstrations": 4,
                "demonstration_starts": 2, "demonstration_evaluations": 40, "starts": 1,
                "evaluations": 10, "fetch_candidates": 2, "search_samples": 500}
    return {"quick": False, "seeds": args.seeds or 8, "queries": args.queries or 25,
            "samples": args.samples or 50000, "burn_in": 1000, "random_demonstrations": 25,
            "demonstration_starts": 10, "demonstration_evaluations": 200, "starts": None,
            "evaluations": None, "fetch_candidates": None, "search_samples": None}


def session_json(cond, method, settings, prep_dir):
    """The session file of one condition and method: the domain's config, then the condition."""
    with open(os.path.join(CONFIGS, cond.domain + ".json")) as f:
        session = json.load(f)
    session.pop("demonstrations_path", None)
    session.update(cond.session)
    session["objective"] = method
    if cond.experiment == "main":
        session["answer_model"] = "approx_pair" if method == "volume_removal" else "ranking"
    session["num_queries"] = settings["queries"]
    session["sampler"] = {"num_samples": settings["samples"], "burn_in": settings["burn_in"]}
    # A seed's conditions share its simulated demonstration: made once (docs/reproduce.md).
    session["demonstration_cache"] = os.path.join(prep_dir, "cache")
    if cond.prep:
        session["demonstrations_path"] = os.path.join(prep_dir, cond.prep + ".json")
        session.pop("num_demonstrations", None)
    if settings["quick"]:
        optimizer = session.setdefault("optimizer", {})
        optimizer["num_starts"] = settings["starts"]
        optimizer["search_samples"] = settings["search_samples"]
        optimizer["max_evaluations_per_start"] = (
            1 if cond.domain == "fetch" else settings["evaluations"])
        if cond.domain == "fetch":
            optimizer["start_candidates"] = settings["fetch_candidates"]
        session["demonstration_starts"] = settings["demonstration_starts"]
        session["demonstration_evaluations"] = settings["demonstration_evaluations"]
    return session


def write_json(path, value):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def run_checked(cmd, what):
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if done.returncode != 0:
        raise SystemExit("reproduce: %s failed (exit %d): %s\n%s" % (
            what, done.returncode, " ".join(shlex.quote(c) for c in cmd), done.stdout))


def prepare(args, settings, prep_dir, needed):
    """The demonstration files the conditions load; each made once, atomically."""
    os.makedirs(prep_dir, exist_ok=True)
    for name in sorted(needed):
        path = os.path.join(prep_dir, name + ".json")
        if os.path.exists(path):
            continue
        if name.startswith("fetch-stored-x"):
            with open(os.path.join(CONFIGS, "fetch_demonstration.json")) as f:
                stored = json.load(f)
            copies = int(name[len("fetch-stored-x"):])
            stored["demonstrations"] = stored["demonstrations"][:1] * copies
            write_json(path, stored)
            continue
        domain, quality = name.split("-")
        random_demos = os.path.join(prep_dir, domain + "-random.json")
        selection = os.path.join(prep_dir, domain + "-selection.json")
        if not os.path.exists(random_demos):
            print("reproduce: preparing %d random-weight %s demonstrations" % (
                settings["random_demonstrations"], domain), file=sys.stderr, flush=True)
            run_checked([args.dempref, "demonstrate", "--domain", domain,
                         "--count", str(settings["random_demonstrations"]),
                         "--starts", str(settings["demonstration_starts"]),
                         "--threads", str(args.jobs), "-o", random_demos],
                        "demonstrate (%s)" % domain)
        if not os.path.exists(selection):
            run_checked([args.dempref, "select-demos", "-i", random_demos,
                         "--samples", str(settings["samples"]), "-o", selection],
                        "select-demos (%s)" % domain)
        with open(random_demos) as f:
            demos = json.load(f)
        with open(selection) as f:
            chosen = json.load(f)
        write_json(path, {"domain": domain, "domain_options": demos["domain_options"],
                          "demonstrations": [chosen[quality]["demonstration"]]})


class Run:
    def __init__(self, cond, method, seed, folder):
        self.cond, self.method, self.seed = cond, method, seed
        self.result = os.path.join(folder, "seed-%d.json" % seed)
        self.config = os.path.join(folder, "session.json")
        self.lines = 0  # query lines seen so far (the first: the demonstrations' posterior)
        self.state = "todo"
        self.started = self.last_line = None


def finished_records(path, queries):
    """The m per query of a finished run's result file, or None when it is not a whole result."""
    try:
        with open(path) as f:
            records = json.load(f)["records"]
        m = [float(r["m"]) for r in records]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if len(m) != queries + 1 or not all(math.isfinite(v) for v in m):
        return None
    return m


class Progress:
    """The bar: runs done, what runs now, and an ETA from each domain's measured time per query."""

    def __init__(self, runs, jobs, queries, stream):
        self.runs, self.jobs, self.queries, self.stream = runs, jobs, queries, stream
        self.lock = threading.Lock()
        self.done = 0
        self.running = []
        self.seconds = {}  # domain -> seconds of query lines seen
        self.lines = {}  # domain -> query lines seen
        self.start = time.time()
        self.tty = stream.isatty()

    def line_seen(self, run, now):
        with self.lock:
            d = run.cond.domain
            self.seconds[d] = self.seconds.get(d, 0.0) + now - run.last_line
            self.lines[d] = self.lines.get(d, 0) + 1
            run.last_line = now
            run.lines += 1

    def eta(self):
        if not self.lines:
            return None
        per_line = {d: self.seconds[d] / self.lines[d] for d in self.lines}
        per_cost = sum(per_line[d] / DOMAIN_COST[d] for d in per_line) / len(per_line)
        left = 0.0
        for run in self.runs:
            if run.state == "done":
                continue
            d = run.cond.domain
            left += max(0, self.queries + 1 - run.lines) * per_line.get(d, per_cost * DOMAIN_COST[d])
        return left / self.jobs

    def draw(self, final=False):
        with self.lock:
            total = len(self.runs)
            width = 30
            filled = int(width * self.done / total) if total else width
            eta = self.eta()
            eta_text = "--" if eta is None else format_seconds(eta)
            now = ", ".join("%s/%s seed %d q%d" % (r.cond.name(), r.method, r.seed, r.lines)
                            for r in self.running[:2])
            text = "[%s%s] %d/%d runs  elapsed %s  ETA %s  %s" % (
                "#" * filled, "." * (width - filled), self.done, total,
                format_seconds(time.time() - self.start), eta_text, now)
            if self.tty:
                columns = 160
                self.stream.write("\r" + text[:columns].ljust(columns))
                if final:
                    self.stream.write("\n")
            else:
                self.stream.write(text + "\n")
            self.stream.flush()


def format_seconds(s):
    s = int(round(s))
    if s >= 3600:
        return "%dh%02dm" % (s // 3600, s % 3600 // 60)
    return "%dm%02ds" % (s // 60, s % 60) if s >= 60 else "%ds" % s


def execute(args, settings, runs, progress):
    """Runs every unfinished run, `args.jobs` at a time; a run's result appears only when whole."""
    stop = threading.Event()
    children = {}

    def one(run):
        if stop.is_set():
            return False
        cmd = [args.dempref, "simulate", "-c", run.config, "--seed", str(run.seed),
               "--result", run.result]
        run.started = run.last_line = time.time()
        with progress.lock:
            progress.running.append(run)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        children[proc.pid] = proc
        output = []
        for line in proc.stdout:
            output.append(line)
            fields = line.split()
            if fields and fields[0].isdigit():
                progress.line_seen(run, time.time())
        code = proc.wait()
        del children[proc.pid]
        with progress.lock:
            progress.running.remove(run)
        if stop.is_set():
            return False
        if code != 0 or finished_records(run.result, settings["queries"]) is None:
            stop.set()
            raise RuntimeError("%s failed (exit %d):\n%s%s" % (
                " ".join(shlex.quote(c) for c in cmd), code, "".join(output[-20:]),
                "" if code else "(its result file is not whole)"))
        with progress.lock:
            run.state = "done"
            progress.done += 1
        if not progress.tty:
            progress.draw()
        return True

    pool = concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs)
    todo = [r for r in runs if r.state != "done"]
    futures = [pool.submit(one, r) for r in todo]
    try:
        while True:
            finished, pending = concurrent.futures.wait(futures, timeout=1.0)
            if progress.tty:
                progress.draw()
            errors = [f.exception() for f in finished if f.exception() is not None]
            if errors:
                raise errors[0]
            if not pending:
                break
    except BaseException:
        stop.set()
        for proc in list(children.values()):
            try:
                os.kill(proc.pid, signal.SIGTERM)  # the children this script started, by pid
            except ProcessLookupError:
                pass
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    progress.draw(final=True)


def present(experiments, conds):
    """The experiments that have a condition among `conds` (--experiments, --domains)."""
    return [(e, title) for e, title in experiments if any(c.experiment == e for c in conds)]


def write_outputs(out, settings, conds, results):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    queries, seeds = settings["queries"], settings["seeds"]
    csv_dir, fig_dir = os.path.join(out, "csv"), os.path.join(out, "figures")
    os.makedirs(csv_dir, exist_ok=True)
    os.makedirs(fig_dir, exist_ok=True)
    written = []
    for cond in conds:
        for method, _ in METHODS:
            path = os.path.join(csv_dir, "%s-%s.csv" % (cond.name(), method))
            rows = results[(cond.name(), method)]
            with open(path + ".tmp", "w", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(["query"] + ["seed_%d" % s for s in range(seeds)])
                for q in range(queries + 1):
                    w.writerow([q] + ["%.6f" % rows[s][q] for s in range(seeds)])
            os.replace(path + ".tmp", path)
            written.append(path)

    stats = {}  # (condition, method) -> (mean, spread) per query
    for key, rows in results.items():
        mean = [sum(r[q] for r in rows) / len(rows) for q in range(queries + 1)]
        std = [math.sqrt(sum((r[q] - mean[q]) ** 2 for r in rows) / max(1, len(rows) - 1))
               for q in range(queries + 1)]
        stats[key] = (mean, std)

    figures = []
    for experiment, title in present(EXPERIMENTS, conds):
        mine = [c for c in conds if c.experiment == experiment]
        domains = [d for d in ["driver", "lander", "fetch"] if any(c.domain == d for c in mine)]
        fig, axes = plt.subplots(len(METHODS), len(domains), squeeze=False,
                                 figsize=(max(8.0, 4.3 * len(domains)), 3.2 * len(METHODS) + 1.6),
                                 sharex=True, sharey=True)
        for row, (method, method_label) in enumerate(METHODS):
            for col, domain in enumerate(domains):
                ax = axes[row][col]
                for i, cond in enumerate(c for c in mine if c.domain == domain):
                    mean, std = stats[(cond.name(), method)]
                    x = list(range(queries + 1))
                    colour = PAPER_COLOURS[i % len(PAPER_COLOURS)]
                    ax.plot(x, mean, color=colour, lw=1.8, label=cond.label)
                    ax.fill_between(x, [max(0, m - s) for m, s in zip(mean, std)],
                                    [min(1, m + s) for m, s in zip(mean, std)], color=colour,
                                    alpha=0.2, lw=0)
                ax.set_xlim(0, queries)
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
                ax.set_ylim(0, 1)
                ax.axhline(0.9, color="0.6", lw=0.6, ls=":")
                ax.grid(alpha=0.3)
                if row == 0:
                    ax.set_title(DOMAIN_LABELS[domain])
                if row == len(METHODS) - 1:
                    ax.set_xlabel("queries")
                if col == 0:
                    ax.set_ylabel("m = E[cos(w, w*)]\n" + method_label)
        # The conditions are the same in every panel: one legend under them all.
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9,
                   frameon=False)
        fig.suptitle("%s\nmean over %d seeds, band = ±1 standard deviation" % (title, seeds),
                     fontsize=11)
        fig.tight_layout(rect=(0, 0.09, 1, 1))
        path = os.path.join(fig_dir, experiment + ".png")
        fig.savefig(path + ".tmp.png", dpi=110)
        plt.close(fig)
        os.replace(path + ".tmp.png", path)
        figures.append(path)

    marks = [q for q in (5, 10, 25) if q <= queries] or [queries]
    lines = ["# DemPref: the paper's simulation experiments", "",
             "%d seeds, %d queries, %d posterior samples%s; m = E[cos(w, w*)] under the posterior, "
             "mean ± standard deviation over seeds. \"m ≥ 0.9 after\": the first query at which "
             "the mean m reaches 0.9." % (seeds, queries, settings["samples"],
                                          " (--quick: small budgets, not the paper's)"
                                          if settings["quick"] else ""), ""]
    for experiment, title in present(EXPERIMENTS, conds):
        lines += ["## " + title, "", "![%s](figures/%s.png)" % (experiment, experiment), "",
                  "| domain | condition | method | " + " | ".join(
                      "m after %d" % q for q in marks) + " | m ≥ 0.9 after |",
                  "|---|---|---|" + "---|" * len(marks) + "---|"]
        for cond in (c for c in conds if c.experiment == experiment):
            for method, method_label in METHODS:
                mean, std = stats[(cond.name(), method)]
                reach = next((q for q in range(queries + 1) if mean[q] >= 0.9), None)
                lines.append("| %s | %s | %s | %s | %s |" % (
                    DOMAIN_LABELS[cond.domain], cond.label, method_label,
                    " | ".join("%.3f ± %.3f" % (mean[q], std[q]) for q in marks),
                    "%d queries" % reach if reach is not None else "not in %d" % queries))
        lines.append("")
    report = os.path.join(out, "report.md")
    with open(report + ".tmp", "w") as f:
        f.write("\n".join(lines))
    os.replace(report + ".tmp", report)
    return written, figures, report


def check_outputs(settings, conds, csvs, figures, report):
    """Every file there and well-formed: CSV shape and values, PNGs that decode and are not blank,
    a report row per condition and method. Raises with the file and what is wrong."""
    import matplotlib.image

    queries, seeds = settings["queries"], settings["seeds"]
    for path in csvs:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if rows[0] != ["query"] + ["seed_%d" % s for s in range(seeds)]:
            raise SystemExit("check: %s: header %r" % (path, rows[0]))
        if len(rows) != queries + 2:
            raise SystemExit("check: %s: %d rows, want %d" % (path, len(rows) - 1, queries + 1))
        for i, row in enumerate(rows[1:]):
            values = [float(v) for v in row[1:]]
            if int(row[0]) != i or len(values) != seeds or not all(-1 <= v <= 1 for v in values):
                raise SystemExit("check: %s: row %d is %r" % (path, i + 1, row))
    for path in figures:
        with open(path, "rb") as f:
            if f.read(8) != b"\x89PNG\r\n\x1a\n":
                raise SystemExit("check: %s is not a PNG" % path)
        image = matplotlib.image.imread(path)
        if image.shape[0] < 300 or image.shape[1] < 400 or float(image.std()) < 0.01:
            raise SystemExit("check: %s: %r image, std %.4f" % (path, image.shape, image.std()))
    with open(report) as f:
        text = f.read()
    want = len(conds) * len(METHODS)
    rows = [l for l in text.splitlines() if l.startswith("| ") and "±" in l]
    if len(rows) != want:
        raise SystemExit("check: %s: %d table rows, want %d" % (report, len(rows), want))
    for experiment, _ in present(EXPERIMENTS, conds):
        if "figures/%s.png" % experiment not in text:
            raise SystemExit("check: %s does not show figures/%s.png" % (report, experiment))


def main():
    parser = argparse.ArgumentParser(
        prog="dempref reproduce",
        description="The paper's three simulation experiments (main, update functions, iterated "
                    "correction) for information gain and volume removal: CSVs, figures, report.")
    parser.add_argument("--out", default="reproduce-out", help="output folder (default %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help="2 seeds, 4 queries, 1,000 samples, tiny budgets: checks the pipeline")
    parser.add_argument("--seeds", type=int, help="seeds per condition (8; --quick 2)")
    parser.add_argument("--queries", type=int, help="queries per session (25; --quick 4)")
    parser.add_argument("--samples", type=int, help="posterior samples (50,000; --quick 1,000)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count(),
                        help="sessions at once (default: every core, %(default)s)")
    parser.add_argument("--experiments", default="main,update,ic",
                        help="comma-separated subset of main,update,ic")
    parser.add_argument("--domains", default="driver,lander,fetch",
                        help="comma-separated subset of driver,lander,fetch")
    parser.add_argument("--dempref", default=os.path.join(ROOT, "build", "tools", "dempref"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    for name, value in [("--seeds", args.seeds), ("--queries", args.queries),
                        ("--samples", args.samples), ("--jobs", args.jobs)]:
        if value is not None and value < 1:
            parser.error("%s must be at least 1, got %d" % (name, value))
    wanted_experiments = args.experiments.split(",")
    wanted_domains = args.domains.split(",")
    for value, known, flag in [(wanted_experiments, [e for e, _ in EXPERIMENTS], "--experiments"),
                               (wanted_domains, list(DOMAIN_LABELS), "--domains")]:
        unknown = [v for v in value if v not in known]
        if unknown:
            parser.error("%s: unknown %s (known: %s)" % (flag, ", ".join(unknown), ", ".join(known)))

    try:
        import matplotlib  # noqa: F401 (checked before hours of runs, used at the end)
    except ImportError:
        raise SystemExit("reproduce: %s has no matplotlib: scripts/install-deps.sh installs Debian's "
                         "python3-matplotlib" % sys.executable)
    settings = settings_of(args)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    plan_path = os.path.join(out, "settings.json")
    if os.path.exists(plan_path):
        try:
            with open(plan_path) as f:
                before = json.load(f)
        except ValueError as e:
            raise SystemExit("reproduce: %s: not the settings this command writes (%s); remove it to "
                             "start again, or choose another --out" % (plan_path, e))
        if before != settings:
            changed = sorted(k for k in set(before) | set(settings) if before.get(k) != settings.get(k))
            raise SystemExit("reproduce: %s holds runs made with other settings (%s: %s there, %s "
                             "now); resume with the same flags or choose another --out" % (
                                 out, ", ".join(changed), [before.get(k) for k in changed],
                                 [settings.get(k) for k in changed]))
    else:
        write_json(plan_path, settings)

    conds = [c for c in conditions()
             if c.experiment in wanted_experiments and c.domain in wanted_domains]
    prep_dir = os.path.join(out, "demonstrations")
    prepare(args, settings, prep_dir, {c.prep for c in conds if c.prep})

    runs = []
    for cond in conds:
        for method, _ in METHODS:
            folder = os.path.join(out, "runs", cond.experiment, cond.domain, cond.key, method)
            os.makedirs(folder, exist_ok=True)
            config = os.path.join(folder, "session.json")
            wanted = session_json(cond, method, settings, prep_dir)
            write_json(config, wanted)
            for seed in range(settings["seeds"]):
                run = Run(cond, method, seed, folder)
                stale = run.result + ".tmp"
                if os.path.exists(stale):
                    os.remove(stale)  # an interrupted run's partial result: it runs again
                if finished_records(run.result, settings["queries"]) is not None:
                    run.state, run.lines = "done", settings["queries"] + 1
                else:
                    run.state = "todo"
                runs.append(run)
    runs.sort(key=lambda r: (-DOMAIN_COST[r.cond.domain], -r.cond.session["num_options"]))
    # What was asked, less the binary (named first): "--dempref=PATH" or "--dempref PATH".
    given, argv = [], sys.argv[1:]
    for i, a in enumerate(argv):
        if a.startswith("--dempref") or (i > 0 and argv[i - 1] == "--dempref"):
            continue
        given.append(shlex.quote(a))
    resume = " ".join([shlex.quote(args.dempref), "reproduce"] + given)
    todo = sum(r.state != "done" for r in runs)
    print("reproduce: %d runs (%d conditions x %d methods x %d seeds), %d finished already, %d to "
          "run on %d cores; outputs in %s\nreproduce: stop it any time (Ctrl-C); this command "
          "resumes it: %s" % (len(runs), len(conds), len(METHODS), settings["seeds"],
                              len(runs) - todo, todo, args.jobs, out, resume), flush=True)
    progress = Progress(runs, args.jobs, settings["queries"], sys.stderr)
    progress.done = len(runs) - todo
    try:
        execute(args, settings, runs, progress)
    except KeyboardInterrupt:
        print("\nreproduce: interrupted; %d of %d runs finished (kept). Resume with: %s" % (
            progress.done, len(runs), resume), file=sys.stderr)
        return 130
    except RuntimeError as e:
        print("\nreproduce: a run failed; the finished ones are kept. %s\nResume with: %s" % (
            e, resume), file=sys.stderr)
        return 1

    results = {}
    for run in runs:
        results.setdefault((run.cond.name(), run.method), [None] * settings["seeds"])[run.seed] = (
            finished_records(run.result, settings["queries"]))
    csvs, figures, report = write_outputs(out, settings, conds, results)
    check_outputs(settings, conds, csvs, figures, report)
    print("reproduce: checked %d CSVs, %d figures and the report" % (len(csvs), len(figures)))
    print("reproduce: report %s\n           figures %s\n           CSVs %s\n           runs %s "
          "(rerunning the same command runs only what is missing)" % (
              report, os.path.join(out, "figures"), os.path.join(out, "csv"),
              os.path.join(out, "runs")))
    return 0


def interrupted(signum, frame):
    raise KeyboardInterrupt  # SIGTERM stops the runs as Ctrl-C does


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, interrupted)
    sys.exit(main())
