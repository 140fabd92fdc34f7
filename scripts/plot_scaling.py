#!/usr/bin/python3
"""Summarises the sessions of scripts/bench-scaling.sh (SIMULATED workers, docs/scaling.md) into
one CSV row each and draws query latency and efficiency against workers.

usage: scripts/plot_scaling.py [--warmup N] RESULTS_DIR OUT.csv OUT.png

Per session (RESULTS_DIR/DOMAIN-TRANSPORT-W/coordinator.json), over the live queries after the
first N (the warm-up, where each simulated worker computes its one real start):
  latency      the coordinator's generation time per query (p50, p95)
  start time   the starts' own times as their candidates report them, summed per query
  fixed        the coordinator's per-query CPU that cannot overlap the starts: the sample set sent
               before any start, and scoring (with rollout) of one candidate after the last start
  ideal        start time / workers + fixed;  efficiency = ideal / latency (median over queries)
  bound        the efficiency that handing out the starts alone allows, with nothing else costing
               anything: one-thread workers each pulling the next start when idle, start times drawn
               from configs/start_times.json (median of 400 draws, seed 0). Whole starts cannot be
               split, so the last ones end at different times: with 4 starts per worker the bound
               is about 0.89 for Fetch and 0.80 for Driver at 64 workers.
  cpu_*        the coordinator's CPU seconds per query by activity (thread CPU clocks), mean
  bus_*        the coordinator's bus messages and bytes per query, sent and received, mean
"""
import csv
import heapq
import json
import math
import os
import random
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

ACTIVITIES = ["grants", "candidates", "scoring", "rollouts", "sample_sets", "heartbeats",
              "in_process", "other", "total"]


def percentile(values, p):
    v = sorted(values)
    pos = p * (len(v) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (pos - lo) * (v[hi] - v[lo])


START_TIMES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs",
                           "start_times.json")


def scheduling_bound(domain, workers, starts, draws=400):
    """Median over draws of (total start time / workers) / makespan of greedy pulling."""
    seconds = json.load(open(START_TIMES))["domains"][domain]["seconds"]
    rng = random.Random(0)
    bounds = []
    for _ in range(draws):
        times = [rng.choice(seconds) for _ in range(starts)]
        free_at = [0.0] * workers
        for t in times:
            heapq.heappush(free_at, heapq.heappop(free_at) + t)
        bounds.append(sum(times) / workers / max(free_at))
    return statistics.median(bounds)


def summarise(path, warmup):
    info = open(os.path.join(path, "session")).read().split()
    domain, transport, workers, starts = info[0], info[1], int(info[2]), int(info[3])
    hosts = int(open(os.path.join(path, "hosts")).read()) if os.path.exists(
        os.path.join(path, "hosts")) else 0
    result = json.load(open(os.path.join(path, "coordinator.json")))
    per_query = [q for q in result["generator"]["per_query"] if not q["cancelled"]][warmup:]
    if not per_query:
        raise ValueError(f"{path}: no query after the {warmup} warm-up one(s)")
    latency, ideal, efficiency = [], [], []
    for q in per_query:
        c = q["cpu_seconds"]
        fixed = c["sample_sets"] + (c["scoring"] + c["rollouts"]) / max(1, q["starts_done"])
        i = q["start_seconds"] / workers + fixed
        latency.append(q["seconds"])
        ideal.append(i)
        efficiency.append(i / q["seconds"] if q["seconds"] > 0 else float("nan"))
    row = {
        "simulated": "SIMULATED", "domain": domain, "transport": transport, "workers": workers,
        "hosts": hosts, "starts": starts, "queries": len(per_query),
        "latency_p50": percentile(latency, 0.5), "latency_p95": percentile(latency, 0.95),
        "start_seconds": statistics.mean(q["start_seconds"] for q in per_query),
        "ideal": statistics.median(ideal), "efficiency": statistics.median(efficiency),
        "bound": scheduling_bound(domain, workers, starts),
        "starts_in_process": sum(q["starts_in_process"] for q in per_query),
        "starts_regranted": sum(q["starts_regranted"] for q in per_query),
        "deadline_hits": sum(1 for q in per_query if q["deadline_hit"]),
    }
    for a in ACTIVITIES:
        row[f"cpu_{a}"] = statistics.mean(q["cpu_seconds"][a] for q in per_query)
    row["cpu_process"] = statistics.mean(q["process_cpu_seconds"] for q in per_query)
    for k in ["sent", "sent_bytes", "received", "received_bytes"]:
        row[f"bus_{k}"] = statistics.mean(q["traffic"]["total"][k] for q in per_query)
    return row


def main():
    args = sys.argv[1:]
    warmup = 1
    if args and args[0] == "--warmup":
        warmup, args = int(args[1]), args[2:]
    if len(args) != 3:
        sys.exit(__doc__)
    results, out_csv, out_png = args
    rows = []
    for name in sorted(os.listdir(results)):
        path = os.path.join(results, name)
        if not os.path.exists(os.path.join(path, "coordinator.json")):
            continue
        try:
            rows.append(summarise(path, warmup))
        except (OSError, ValueError, KeyError) as e:
            print(f"plot_scaling.py: {path} left out: {e}", file=sys.stderr)
    if not rows:
        sys.exit(f"plot_scaling.py: no session results under {results}")
    rows.sort(key=lambda r: (r["domain"], r["transport"], r["workers"]))
    with open(out_csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    fig, (ax_lat, ax_eff) = plt.subplots(1, 2, figsize=(11, 4.4))
    series = sorted({(r["domain"], r["transport"]) for r in rows})
    for domain, transport in series:
        rs = [r for r in rows if r["domain"] == domain and r["transport"] == transport]
        x = [r["workers"] for r in rs]
        line, = ax_lat.plot(x, [r["latency_p50"] for r in rs], "o-", ms=4,
                            label=f"{domain} {transport} p50")
        ax_lat.plot(x, [r["ideal"] for r in rs], ":", color=line.get_color(),
                    label=f"{domain} {transport} ideal")
        ax_eff.plot(x, [r["efficiency"] for r in rs], "o-", ms=4, color=line.get_color(),
                    label=f"{domain} {transport}")
    for domain in sorted({r["domain"] for r in rows}):
        rs = sorted({(r["workers"], r["bound"]) for r in rows if r["domain"] == domain})
        ax_eff.plot([w for w, _ in rs], [b for _, b in rs], "--", lw=1, color="black",
                    alpha=0.5 if domain == "driver" else 0.9,
                    label=f"{domain}: bound of whole starts")
    for ax in (ax_lat, ax_eff):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("SIMULATED workers (1 thread each)")
        ax.grid(True, which="both", alpha=0.3)
        xs = sorted({r["workers"] for r in rows})
        ax.set_xticks(xs)
        ax.set_xticklabels([str(v) for v in xs])
    ax_lat.set_yscale("log")
    ax_lat.set_yticks([t for t in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20)
                       if min(r["ideal"] for r in rows) / 2 <= t <= 2 * max(r["latency_p95"] for r in rows)])
    ax_lat.get_yaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax_lat.minorticks_off()
    ax_lat.set_ylabel("query latency, s")
    ax_lat.legend(fontsize=7)
    ax_eff.axhline(0.9, color="grey", ls="--", lw=1)
    ax_eff.set_ylabel("efficiency = ideal / latency (p50)")
    ax_eff.set_ylim(0, max(1.05, max(r["efficiency"] for r in rows if not math.isnan(r["efficiency"])) + 0.05))
    ax_eff.legend(fontsize=7)
    queries = sorted({r["queries"] for r in rows})
    fig.suptitle(f"SIMULATED workers: one coordinator, starts = {rows[0]['starts'] // rows[0]['workers']}"
                 f" x workers, {'/'.join(map(str, queries))} queries per point")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    print(f"wrote {out_csv} and {out_png} ({len(rows)} sessions, SIMULATED workers)")


if __name__ == "__main__":
    main()
