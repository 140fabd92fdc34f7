#!/usr/bin/python3
"""Draws bench_local_search CSVs: objective reached against CPU seconds per query, one panel per
posterior (answers so far), one curve per search family (labels that differ only in their budget),
medians over the query seeds. Also prints the table docs/local_search.md shows.

usage: scripts/plot_local_search.py OUT.png SHIPPED_LABEL RESULTS.csv [RESULTS.csv ...]
(SHIPPED_LABEL: the method the config now uses, drawn as a red star)
"""
import csv
import re
import statistics
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def is_old_default(label):
    return "(today)" in label or "(before)" in label


def family(label):
    # "screen 2x8 + sbplx 100" -> "screen 2x8 + sbplx"; "screen 6x8" -> "screening only";
    # "lbfgs 2x20" -> "lbfgs from random points"; Driver's "lbfgs 8x200 @1000" -> "lbfgs on 1000
    # samples", "lbfgs 12x200 @1000 +10 @5000" -> "lbfgs on 1000, refined on 5000"; Fetch's
    # "pool 6x4" -> "pooled screening"
    label = re.sub(r" \((today|before|shipped)\)", "", label)
    driver = re.match(r"(\w+) \d+x\d+ @(\d+)(?: \+\d+ @(\d+))?", label)
    if driver:
        name, coarse, fine = driver.groups()
        return f"{name} on {coarse}, refined on {fine}" if fine else f"{name} on {coarse} samples"
    if "+" in label:
        return re.sub(r" \d+( step [0-9.]+)?$", lambda m: m.group(1) or "", label)
    if label.startswith("pool"):
        return "pooled screening"
    return "screening only" if label.startswith("screen") else label.split()[0] + " from random points"


def main():
    out, shipped, paths = sys.argv[1], sys.argv[2], sys.argv[3:]
    rows, seen = [], set()
    for p in paths:  # a (posterior, seed, method) measured in two files counts once (the first)
        for r in csv.DictReader(open(p)):
            key = (r["answers"], r["seed"], r["method"])
            if key not in seen:
                seen.add(key)
                rows.append(r)
    domain = rows[0]["domain"]
    answers = sorted({int(r["answers"]) for r in rows})
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cell = defaultdict(list)  # (answers, method) -> rows
    for r in rows:
        cell[(int(r["answers"]), r["method"])].append(r)
    fig, axes = plt.subplots(1, len(answers), figsize=(5.2 * len(answers), 4.4), squeeze=False)
    for ax, a in zip(axes[0], answers):
        curves = defaultdict(list)
        for m in methods:
            rs = cell[(a, m)]
            if not rs:
                continue
            cpu = statistics.median(float(r["cpu_seconds"]) for r in rs)
            obj = statistics.median(float(r["objective"]) for r in rs)
            curves[family(m)].append((cpu, obj, m))
        for fam, pts in curves.items():
            pts.sort()
            style = "o-" if "+" in fam or fam.startswith("lbfgs") else "s--"
            ax.plot([p[0] for p in pts], [p[1] for p in pts], style, label=fam, ms=4)
            for p in pts:
                if is_old_default(p[2]):
                    ax.plot(p[0], p[1], "k*", ms=13, zorder=5)
                if p[2] == shipped:
                    ax.plot(p[0], p[1], "r*", ms=13, zorder=5)
        ax.set_xscale("log")
        ax.set_xlabel("CPU seconds per query (one thread; / 2 = latency on 2 workers)")
        ax.set_ylabel("objective (information gain, full sample set), median")
        ax.set_title(f"{domain}: posterior after {a} answers")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{domain}: objective reached against CPU time (black star: the old default, red: the new)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)

    # Table: per method, median CPU s and, per posterior, median and worst objective.
    head = "| method | CPU s / query (median) | " + " | ".join(
        f"objective after {a} (median / worst)" for a in answers) + " |"
    print(head)
    print("|" + "---|" * (2 + len(answers)))
    for m in methods:
        rs = [r for a in answers for r in cell[(a, m)]]
        cpu = statistics.median(float(r["cpu_seconds"]) for r in rs)
        parts = []
        for a in answers:
            objs = [float(r["objective"]) for r in cell[(a, m)]]
            parts.append(f"{statistics.median(objs):.4f} / {min(objs):.4f}" if objs else "-")
        print(f"| {m} | {cpu:.3f} | " + " | ".join(parts) + " |")


if __name__ == "__main__":
    main()
