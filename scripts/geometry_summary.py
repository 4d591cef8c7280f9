#!/usr/bin/env python3
"""results/checks/embedding-geometry/summary.csv from the `hyar geometry` JSONs kept beside it: one row per
run and checkpoint with the embedding table's spacing and norms, where the greedy e sits in its cell (its
distance to the nearest row, its margin to the cell's edge) and how often exploration noise of each sigma
crosses into another cell; with a run's logs at hand, also its exploring and greedy success over the 50k
steps before the checkpoint (the decline's two faces).

usage: scripts/geometry_summary.py ROOT [TAG=RUN_DIR ...] [--out FILE]
ROOT holds one folder per run (its tag), each with geometry-<step>.json (`hyar geometry --run RUN_DIR --out
ROOT/TAG/geometry-<step>.json`, one per checkpoint along the run, or all at once with `hyar geometry --run
RUN_DIR --kept --out ROOT/TAG`). TAG=RUN_DIR names the run directory
(progress.csv, eval.csv) of a tag; a tag without one keeps the success columns ROOT/summary.csv already
holds for its checkpoints (a run's logs need not outlive the machine it ran on; the summary's figures must),
and gets empty ones where it holds none. Writes ROOT/summary.csv (or --out; `-` for stdout)."""
import argparse
import csv
import json
import sys
from pathlib import Path

HEADER = [
    "run", "total_steps", "row_spacing_median", "row_norm_median", "e_norm_median", "e_to_row_median",
    "margin_median", "margin_p10", "crossing_sigma_0.05", "crossing_sigma_0.1", "crossing_sigma_0.2",
    "actions_used", "exploring_success_last_50k", "greedy_success_last_50k",
]


def window_mean(rows, key, lo, hi):
    v = [float(r[key]) for r in rows if lo < int(r["total_steps"]) <= hi]
    return f"{sum(v) / len(v):.3f}" if v else ""


def summary_rows(root: Path, logs: dict):
    rows = []
    for tag_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        tag = tag_dir.name
        prog = ev = []
        if tag in logs:
            prog = list(csv.DictReader(open(logs[tag] / "progress.csv")))
            ev = list(csv.DictReader(open(logs[tag] / "eval.csv")))
        for f in sorted(tag_dir.glob("geometry-*.json"), key=lambda p: int(p.stem.split("-")[-1])):
            j = json.load(open(f))
            t = j["total_steps"]
            e_norm = (j.get("e_norm") or {}).get("median")
            lo = max(0, t - 50_000)
            rows.append(
                [tag, t, f"{j['row_spacing']['median']:.3f}", f"{j['row_norm']['median']:.3f}",
                 "" if e_norm is None else f"{e_norm:.3f}", f"{j['to_nearest']['median']:.3f}",
                 f"{j['margin']['median']:.3f}", f"{j['margin']['p10']:.3f}"]
                + [f"{c:.3f}" for c in j["crossing"]]
                + [j["actions_used"], window_mean(prog, "success", lo, t), window_mean(ev, "success_rate", lo, t)]
            )
    return rows


def keep_success(rows, previous: Path, logs: dict):
    """The success columns of `previous` (an earlier summary) for each row of a tag without logs."""
    if not previous.is_file():
        return
    old = {(r["run"], r["total_steps"]): r for r in csv.DictReader(open(previous))}
    for row in rows:
        before = old.get((row[0], str(row[1])))
        if row[0] not in logs and before is not None:
            row[-2:] = [before["exploring_success_last_50k"], before["greedy_success_last_50k"]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder of per-run geometry folders")
    ap.add_argument("logs", nargs="*", metavar="TAG=RUN_DIR", help="a tag's run directory, for the success columns")
    ap.add_argument("--out", default=None, help="output file (default ROOT/summary.csv; - for stdout)")
    a = ap.parse_args(argv)
    if not a.root.is_dir():
        ap.error(f"{a.root} is not a directory")
    logs = {}
    for item in a.logs:
        tag, sep, d = item.partition("=")
        if not sep or not tag or not d:
            ap.error(f"expected TAG=RUN_DIR, got {item!r}")
        if not (a.root / tag).is_dir():
            ap.error(f"{tag}: no such run folder under {a.root}")
        for f in ("progress.csv", "eval.csv"):
            if not (Path(d) / f).is_file():
                ap.error(f"{tag}={d}: {d} has no {f}")
        logs[tag] = Path(d)
    rows = summary_rows(a.root, logs)
    keep_success(rows, a.root / "summary.csv", logs)
    out = sys.stdout if a.out == "-" else open(a.out or a.root / "summary.csv", "w", newline="")
    w = csv.writer(out)
    w.writerow(HEADER)
    w.writerows(rows)


if __name__ == "__main__":
    main()
