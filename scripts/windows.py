#!/usr/bin/env python3
"""A run's course in windows of env steps, several runs side by side: the figures results/README.md
quotes for a run ("greedy success per 100k steps ..."). Per window and run: the mean greedy
evaluation score (eval.csv), the mean success (or return) of the training episodes ending in it
(progress.csv, the exploring policy), the median critic loss and the mean share of sampled
latents whose discrete part RSC relabelled (HyAR; empty for other algorithms). The runs kept in
results/runs hold no progress.csv: for those, the greedy score alone.

usage: scripts/windows.py RUN_DIR... [--every 100000] [--from STEP] [--csv]
A fork's logs begin with its source's rows: --from STEP shows only the windows from STEP on (e.g. the
fork's step), so a fork and its source line up window by window. --csv writes one row per run and
window (run, start, end, greedy, exploring, critic_loss, rsc_discrete) for plotting."""
import argparse
import csv
import statistics
import sys
from pathlib import Path


def windows(run: Path, every: int, start: int):
    """{window start: (greedy, exploring, critic loss, rsc discrete)} of one run directory."""
    cells = {}

    def cell(step):
        # An evaluation at exactly k * every closes window k - 1, as an episode ending there does.
        w = max(start, (step - 1) // every * every)
        return cells.setdefault(w, {"greedy": [], "explore": [], "loss": [], "rsc": []})

    for row in csv.DictReader(open(run / "eval.csv")):
        step = int(row["total_steps"])
        if step > start:
            cell(step)["greedy"].append(float(row["score"]))
    val = lambda row, key: float(row[key]) if (row.get(key) or "") != "" else None
    progress = run / "progress.csv"
    for row in csv.DictReader(open(progress)) if progress.is_file() else []:
        step = int(row["total_steps"])
        if step <= start:
            continue
        c = cell(step)
        success = val(row, "success")
        c["explore"].append(success if success is not None else val(row, "return"))
        # An episode without an update (before learning starts) logs a loss of 0.
        if val(row, "critic_loss") is not None and (val(row, "updates") or 0) > 0:
            c["loss"].append(val(row, "critic_loss"))
        if val(row, "rsc_discrete") is not None:
            c["rsc"].append(val(row, "rsc_discrete"))
    out = {}
    for w, c in sorted(cells.items()):
        mean = lambda xs: statistics.fmean(xs) if xs else None
        med = lambda xs: statistics.median(xs) if xs else None
        out[w] = (mean(c["greedy"]), mean(c["explore"]), med(c["loss"]), mean(c["rsc"]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (eval.csv; progress.csv if there)")
    ap.add_argument("--every", type=int, default=100_000, help="window length in env steps (100000)")
    ap.add_argument("--from", dest="start", type=int, default=0, help="first step shown (0)")
    ap.add_argument("--csv", action="store_true", help="one CSV row per run and window")
    a = ap.parse_args(argv)
    if a.every <= 0:
        ap.error(f"--every must be positive, got {a.every}")
    for r in a.runs:
        if not (r / "eval.csv").is_file():
            ap.error(f"{r} has no eval.csv: not a run directory")
    fmt = lambda x, p=2: "-" if x is None else f"{x:.{p}f}"
    if a.csv:
        w = csv.writer(sys.stdout)
        w.writerow(["run", "start", "end", "greedy", "exploring", "critic_loss", "rsc_discrete"])
        for r in a.runs:
            for s, (g, e, l, k) in windows(r, a.every, a.start).items():
                end = (s // a.every + 1) * a.every
                w.writerow([str(r), s, end] + ["" if x is None else f"{x:.6g}" for x in (g, e, l, k)])
        return
    for r in a.runs:
        ws = windows(r, a.every, a.start)
        print(r)
        for name, i, p, scale in [("greedy", 0, 2, 1), ("exploring", 1, 2, 1), ("critic loss", 2, 3, 1), ("rsc discrete %", 3, 1, 100)]:
            vals = [None if v[i] is None else v[i] * scale for v in ws.values()]
            print(f"  {name:15s}", " ".join(fmt(x, p) for x in vals))


if __name__ == "__main__":
    main()
