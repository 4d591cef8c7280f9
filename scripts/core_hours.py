#!/usr/bin/env python3
"""The compute behind the results: core-hours of every training run kept under results/, by what
the run is for (a Table 2 cell under the CODE defaults, a named profile, a diagnosis) and by
algorithm family (HyAR-TD3 and HyAR-DDPG, or the baselines).

A run's cost is its wall time (`wall_s`: final.json's for a finished run, its eval.csv's last row
for one stopped early), which `hyar train` carries across resumes. Runs are trained on one thread
each, one per core, so wall time is core time. A fork (fork.json) starts from its source's wall
time and logs; only what it added is counted (its last wall_s less the one at its fork step). Not
counted: time lost to an interrupted run since its last checkpoint, builds, tests and the mutation
pass (docs/mutation-testing.md). The same run kept in two places is counted once,
under runs/ if it is there.

usage: scripts/core_hours.py [RESULTS_DIR] [--runs]
RESULTS_DIR defaults to the repository's results/; --runs lists every run with its hours."""
import argparse
import csv
import json
import tomllib
from collections import defaultdict
from pathlib import Path

HYAR = {"hyar-td3", "hyar-ddpg"}
# Where a run directory's path (relative to results/) puts it, by its first component.
DIAGNOSES = {"checks", "options", "sanity"}


def last_row(eval_csv: Path, at_step=None):
    """(total_steps, wall_s) of eval.csv's last row (the last at or before at_step when given), or None."""
    last = None
    with open(eval_csv) as f:
        for row in csv.DictReader(f):
            if at_step is not None and int(row["total_steps"]) > at_step:
                break
            last = int(row["total_steps"]), float(row["wall_s"])
    return last


def run_cost(run: Path):
    """(env, algo, seed, total_steps, hours, key) of one run directory, or None without a config."""
    cfg_path = run / "config.toml"
    if not cfg_path.exists():
        return None
    cfg = tomllib.loads(cfg_path.read_text())
    final = run / "final.json"
    if final.exists():
        f = json.loads(final.read_text())
        wall, steps = float(f["wall_s"]), int(f["total_steps"])
    else:
        last = last_row(run / "eval.csv")
        if last is None:
            return None
        steps, wall = last
    # A copy of the same run holds the same config, fork record, step count and wall time to the
    # microsecond (the wall time as recorded: a fork's own share could match another run's).
    fork = run / "fork.json"
    record = fork.read_text() if fork.exists() else ""
    key = (cfg["env"], cfg["algo"], cfg["seed"], steps, round(wall, 3), cfg_path.read_text(), record)
    if record:
        at = last_row(run / "eval.csv", json.loads(record)["at_step"])
        wall -= at[1] if at else 0.0
    return cfg["env"], cfg["algo"], cfg["seed"], steps, wall / 3600.0, key


def purpose(rel: Path):
    """What a run directory under results/ is for: 'Table 2 (CODE defaults)', 'profile NAME',
    'diagnosis (checks/NAME)', ..."""
    parts = rel.parts
    if parts[0] == "runs":
        # runs/<env>/<algo>/seedK is Table 2's; runs/<profile>/<env>/<algo>/seedK a profile's.
        return "Table 2 (CODE defaults)" if len(parts) == 4 else f"profile {parts[1]}"
    if parts[0] in DIAGNOSES:
        return f"diagnosis ({parts[0]}/{parts[1]})" if len(parts) > 1 else f"diagnosis ({parts[0]})"
    return parts[0]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("results", nargs="?", type=Path, default=Path(__file__).resolve().parent.parent / "results")
    p.add_argument("--runs", action="store_true", help="list every run with its hours")
    a = p.parse_args()
    if not a.results.is_dir():
        p.error(f"no such directory: {a.results}")
    seen = set()
    runs = []
    # Table 2's and the profiles' runs first: a run also kept in a check is counted where the tables use it.
    found = sorted(a.results.rglob("eval.csv"), key=lambda ev: (ev.relative_to(a.results).parts[0] != "runs", str(ev)))
    for ev in found:
        rel = ev.parent.relative_to(a.results)
        if rel.parts[0] == "mutants":
            continue
        c = run_cost(ev.parent)
        if c is None or c[5] in seen:
            continue
        seen.add(c[5])
        runs.append((rel, purpose(rel), *c[:5]))
    if a.runs:
        print("| run | purpose | env | algorithm | seed | steps | core-hours |")
        print("|---|---|---|---|---|---|---|")
        for rel, why, env, algo, seed, steps, h in runs:
            print(f"| {rel} | {why} | {env} | {algo} | {seed} | {steps} | {h:.2f} |")
        print()

    # Per purpose: runs and hours, HyAR's and the baselines'.
    table = defaultdict(lambda: [0, 0.0, 0, 0.0])
    for _rel, why, _env, algo, _seed, _steps, h in runs:
        cell = table[why]
        i = 0 if algo in HYAR else 2
        cell[i] += 1
        cell[i + 1] += h
    order = sorted(table, key=lambda w: (not w.startswith("Table"), not w.startswith("profile"), w))
    print("| purpose | HyAR runs | HyAR core-hours | baseline runs | baseline core-hours |")
    print("|---|---|---|---|---|")
    tot = [0, 0.0, 0, 0.0]
    for why in order:
        c = table[why]
        tot = [x + y for x, y in zip(tot, c)]
        print(f"| {why} | {c[0]} | {c[1]:.1f} | {c[2]} | {c[3]:.1f} |")
    print(f"| all | {tot[0]} | {tot[1]:.1f} | {tot[2]} | {tot[3]:.1f} |")


if __name__ == "__main__":
    main()
