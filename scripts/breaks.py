#!/usr/bin/env python3
"""When a run breaks: per run, the first window of env steps whose mean greedy score falls below
a share of the best window before it, and whether the run comes back. The figures results/README.md
quotes for "where do the Hard Move runs break" (e.g. HyAR-DDPG's single critic against its twin).

usage: scripts/breaks.py RUN_DIR... [--every 50000] [--drop 0.6] [--min-peak 0.6] [--back 0.9] [--csv]
A break is counted once the best window so far has reached --min-peak (a run that never learns has no
break), at the first window under --drop x that best. The run is back at the first later window at or
above --back x the best before the break. Windows as scripts/windows.py makes them (eval.csv alone)."""
import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from windows import windows  # noqa: E402


def find_break(greedy, drop, min_peak, back):
    """(best before, break index, break value, back index, best over the run) of a list of window
    means; the indices None where there is no break or no return."""
    best = max(greedy, default=0.0)
    peak = 0.0
    for i, x in enumerate(greedy):
        if peak >= min_peak and x < drop * peak:
            again = next((j for j in range(i + 1, len(greedy)) if greedy[j] >= back * peak), None)
            return peak, i, x, again, best
        peak = max(peak, x)
    return peak, None, None, None, best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (eval.csv)")
    ap.add_argument("--every", type=int, default=50_000, help="window length in env steps (50000)")
    ap.add_argument("--drop", type=float, default=0.6, help="a break: a window under this share of the best before it (0.6)")
    ap.add_argument("--min-peak", type=float, default=0.6, help="the best window a run must reach before a break counts (0.6)")
    ap.add_argument("--back", type=float, default=0.9, help="back: a later window at this share of the best before the break (0.9)")
    ap.add_argument("--csv", action="store_true", help="one CSV row per run")
    a = ap.parse_args(argv)
    if a.every <= 0:
        ap.error(f"--every must be positive, got {a.every}")
    for name in ("drop", "back"):
        if not 0 < getattr(a, name) <= 1:
            ap.error(f"--{name} must be in (0, 1], got {getattr(a, name)}")
    for r in a.runs:
        if not (r / "eval.csv").is_file():
            ap.error(f"{r} has no eval.csv: not a run directory")
    rows = []
    for r in a.runs:
        # Windows without an evaluation (an eval interval longer than the window) are left out,
        # each kept window named by its own start.
        kept = [(s, g) for s, (g, *_) in windows(r, a.every, 0).items() if g is not None]
        starts, greedy = [s for s, _ in kept], [g for _, g in kept]
        span = lambda i: "" if i is None else f"{starts[i]}-{starts[i] + a.every}"
        peak, i, x, j, best = find_break(greedy, a.drop, a.min_peak, a.back)
        rows.append([str(r), f"{best:.3f}", f"{peak:.3f}" if i is not None else "", span(i),
                     "" if x is None else f"{x:.3f}", span(j), f"{greedy[-1]:.3f}" if greedy else ""])
    head = ["run", "best", "best_before_break", "break", "break_score", "back", "last"]
    if a.csv:
        w = csv.writer(sys.stdout)
        w.writerow(head)
        w.writerows(rows)
        return
    width = max(len(r[0]) for r in rows)
    for r in rows:
        brk = "no break" if not r[3] else f"break at {r[3]} to {r[4]} (best before {r[2]}), " + (f"back at {r[5]}" if r[5] else "not back")
        print(f"{r[0]:{width}s}  best {r[1]}  {brk}  last {r[6]}")


if __name__ == "__main__":
    main()
