#!/usr/bin/env python3
"""Does a shorter budget rank runs as the full one does? The question to answer before a
diagnosis may use a shorter protocol than the paper's budget: every pair of finished runs at the
paper's budget of one cell (env and algorithm; any config, so the CODE against its profiles and options) is
ranked by a window early in training and by the mean over the last 10 % of it, and the table says
in how many pairs the two rankings agree. Pairs whose last-10 % means differ by less than --tie are
left out (the full budget does not separate them either). "same seed" counts only the pairs of
one seed under two configs: the comparison a profile's test makes.

A window at fraction f of the budget is the mean evaluation score over the env steps
((f - 0.1) * budget, f * budget]. Forks (fork.json) are left out: their logs begin with their
source's rows.

usage: scripts/short_protocol.py [DIR...] [--tie 0.05] [--at 0.2,0.3,0.5,0.7] [--algos A,B] [--runs]
DIR defaults to results/runs, results/options and results/checks; --runs lists every run's windows."""
import argparse
import csv
import itertools
import tomllib
from pathlib import Path

# The paper's budgets (env steps); a run of another length (a diagnosis on a shorter protocol) is
# left out: the question is how a part of the paper's budget ranks what the whole of it ranks.
BUDGET = {"platform": 200_000, "goal": 300_000, "hard-goal": 300_000}
FULL = 1_000_000  # Catch Point and Hard Move n


def run_windows(run: Path, fractions):
    """(env, algo, seed, budget, {fraction: window mean}, last 10 %) of a finished run, or None."""
    if not (run / "final.json").exists() or (run / "fork.json").exists():
        return None
    cfg = tomllib.loads((run / "config.toml").read_text())
    budget = cfg["train"]["total_steps"]
    if budget != BUDGET.get(cfg["env"], FULL):
        return None
    evals = [(int(r["total_steps"]), float(r["score"])) for r in csv.DictReader(open(run / "eval.csv"))]
    if not evals or evals[-1][0] < budget:
        return None

    def mean(lo, hi):
        xs = [s for t, s in evals if lo < t <= hi]
        return sum(xs) / len(xs) if xs else float("nan")

    early = {f: mean((f - 0.1) * budget, f * budget) for f in fractions}
    return cfg["env"], cfg["algo"], cfg["seed"], budget, early, mean(0.9 * budget, budget)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="*", type=Path)
    p.add_argument("--tie", type=float, default=0.05, help="pairs closer than this at the end are left out")
    p.add_argument("--at", default="0.2,0.3,0.5,0.7", help="fractions of the budget to rank at")
    p.add_argument("--runs", action="store_true", help="list every run's windows too")
    p.add_argument("--algos", help="comma-separated algorithms to count (default: every one with runs)")
    a = p.parse_args()
    fractions = [float(x) for x in a.at.split(",")]
    if not all(0.1 <= f <= 0.9 for f in fractions):
        p.error(f"--at {a.at}: each fraction must lie in [0.1, 0.9] (a window is the 10 % of the budget before it)")
    root = Path(__file__).resolve().parent.parent / "results"
    dirs = a.dirs or [root / "runs", root / "options", root / "checks"]
    missing = [str(d) for d in dirs if not d.is_dir()]
    if missing:
        p.error(f"no such directory: {', '.join(missing)}")
    algos = a.algos.split(",") if a.algos else None
    runs = []
    for d in dirs:
        for final in sorted(d.rglob("final.json")):
            w = run_windows(final.parent, fractions)
            if w and (algos is None or w[1] in algos):
                runs.append((final.parent, *w))
    runs.sort(key=lambda r: (r[1], r[2], r[3], str(r[0])))
    if a.runs:
        print("| run | seed | " + " | ".join(f"{f:.0%}" for f in fractions) + " | last 10 % |")
        print("|---|---|" + "---|" * (len(fractions) + 1))
        for run, _env, _algo, seed, _b, early, last in runs:
            cells = " | ".join(f"{early[f]:.3f}" for f in fractions)
            print(f"| {run} | {seed} | {cells} | {last:.3f} |")
        print()

    # Per cell: pairs agreeing / pairs counted, all pairs and same-seed pairs, per fraction.
    print("| env | algorithm | runs | pairs | " + " | ".join(f"agree at {f:.0%}" for f in fractions) + " |")
    print("|---|---|---|---|" + "---|" * len(fractions))
    totals = {(f, same): [0, 0] for f in fractions for same in (False, True)}
    for (env, algo), cell in itertools.groupby(runs, key=lambda r: (r[1], r[2])):
        cell = list(cell)
        agree = {(f, same): [0, 0] for f in fractions for same in (False, True)}
        for x, y in itertools.combinations(cell, 2):
            if abs(x[6] - y[6]) < a.tie:
                continue
            for f in fractions:
                ok = (x[5][f] - y[5][f]) * (x[6] - y[6]) > 0
                for same in (False, True):
                    if same and x[3] != y[3]:
                        continue
                    agree[f, same][0] += ok
                    agree[f, same][1] += 1
                    totals[f, same][0] += ok
                    totals[f, same][1] += 1
        n_pairs = agree[fractions[0], False][1]
        if n_pairs == 0:
            continue
        cells = " | ".join(fmt(agree[f, False], agree[f, True]) for f in fractions)
        print(f"| {env} | {algo} | {len(cell)} | {n_pairs} | {cells} |")
    cells = " | ".join(fmt(totals[f, False], totals[f, True]) for f in fractions)
    print(f"| all | | {len(runs)} | {totals[fractions[0], False][1]} | {cells} |")


def fmt(all_pairs, same_seed):
    """`agree/pairs (same seed: agree/pairs)`."""
    s = f"{all_pairs[0]}/{all_pairs[1]}"
    if same_seed[1]:
        s += f" (same seed {same_seed[0]}/{same_seed[1]})"
    return s


if __name__ == "__main__":
    main()
