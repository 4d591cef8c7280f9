"""scripts/windows.py: a run's figures per window of env steps, as results/README.md quotes them."""
import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "windows.py"


def write_run(d: Path, evals, episodes):
    d.mkdir(parents=True)
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["total_steps", "episode", "score", "mean_return", "success_rate", "mean_length", "train_return_last100", "wall_s"])
        for step, score in evals:
            w.writerow([step, 0, score, 0, score, 0, 0, 1.0])
    with open(d / "progress.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "total_steps", "length", "return", "success", "updates", "critic_loss", "actor_loss", "rsc_discrete", "rsc_continuous", "repr_loss", "wall_s"])
        for i, (step, success, updates, loss, rsc) in enumerate(episodes):
            w.writerow([i + 1, step, 10, 0.5, success, updates, loss, 0, rsc, 0, "", 1.0])


def run(*args):
    out = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)
    return out.returncode, out.stdout, out.stderr


def test_windows_average_each_window_and_line_up_a_fork_from_its_step(tmp_path):
    d = tmp_path / "run"
    # Evaluations at 50, 100 (closing the first window), 150, 200; episodes: one before learning
    # starts (no update, its loss of 0 left out of the median), the rest learning.
    write_run(
        d,
        [(50, 0.2), (100, 0.4), (150, 0.6), (200, 1.0)],
        [(40, 0, 0, 0.0, 0.0), (90, 1, 5, 3.0, 0.1), (100, 0, 5, 1.0, 0.3), (160, 1, 5, 2.0, 0.2), (200, 1, 5, 4.0, 0.4)],
    )
    code, out, err = run(d, "--every", 100, "--csv")
    assert code == 0, err
    rows = list(csv.DictReader(out.splitlines()))
    assert [(r["start"], r["end"]) for r in rows] == [("0", "100"), ("100", "200")]
    first, second = rows
    assert float(first["greedy"]) == 0.3 and float(second["greedy"]) == 0.8
    assert abs(float(first["exploring"]) - 1 / 3) < 1e-6 and float(second["exploring"]) == 1.0
    assert float(first["critic_loss"]) == 2.0 and float(second["critic_loss"]) == 3.0
    assert abs(float(first["rsc_discrete"]) - 0.4 / 3) < 1e-6 and abs(float(second["rsc_discrete"]) - 0.3) < 1e-6
    # From step 100 on (a fork's step): the source's rows before it are left out.
    code, out, err = run(d, "--every", 100, "--from", 100, "--csv")
    rows = list(csv.DictReader(out.splitlines()))
    assert [(r["start"], r["greedy"]) for r in rows] == [("100", "0.8")]
    # The table's runs keep eval.csv only: the greedy line alone.
    (d / "progress.csv").unlink()
    code, out, err = run(d, "--every", 100)
    assert code == 0, err
    assert "greedy          0.30 0.80" in out and "exploring       - -" in out


def test_windows_refuses_what_is_not_a_run(tmp_path):
    code, _, err = run(tmp_path, "--every", 100)
    assert code == 2 and "has no eval.csv: not a run directory" in err
    write_run(tmp_path / "r", [(100, 0.5)], [])
    code, _, err = run(tmp_path / "r", "--every", 0)
    assert code == 2 and "--every must be positive, got 0" in err


GEOMETRY = SCRIPT.parent / "geometry_summary.py"


def test_geometry_summary_lists_each_checkpoint_with_its_run_success_before_it(tmp_path):
    import json

    root = tmp_path / "geo"
    for step, margin in [(100, 0.2), (60, 0.3)]:
        (root / "tag").mkdir(parents=True, exist_ok=True)
        g = {
            "total_steps": step,
            "row_spacing": {"median": 0.7},
            "row_norm": {"median": 1.1},
            "e_norm": {"median": 0.9},
            "to_nearest": {"median": 0.4},
            "margin": {"median": margin, "p10": margin / 2},
            "crossing": [0.01, 0.1, 0.4],
            "actions_used": 7,
        }
        (root / "tag" / f"geometry-{step}.json").write_text(json.dumps(g))
    write_run(tmp_path / "run", [(50, 0.2), (100, 0.6)], [(40, 0, 0, 0, 0), (90, 1, 5, 1, 0)])
    out = subprocess.run(
        [sys.executable, str(GEOMETRY), str(root), f"tag={tmp_path / 'run'}", "--out", "-"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(out.stdout.splitlines()))
    # In step order; the success columns average what ended in the 50k steps up to each checkpoint.
    assert [r["total_steps"] for r in rows] == ["60", "100"]
    assert rows[1]["margin_median"] == "0.200" and rows[1]["crossing_sigma_0.1"] == "0.100"
    assert (rows[0]["exploring_success_last_50k"], rows[0]["greedy_success_last_50k"]) == ("0.000", "0.200")
    assert (rows[1]["exploring_success_last_50k"], rows[1]["greedy_success_last_50k"]) == ("0.500", "0.400")
    # Without the run's logs: the geometry alone; written to ROOT/summary.csv by default.
    assert subprocess.run([sys.executable, str(GEOMETRY), str(root)]).returncode == 0
    rows = list(csv.DictReader(open(root / "summary.csv")))
    assert rows[0]["greedy_success_last_50k"] == "" and rows[0]["actions_used"] == "7"
    for bad, want in [("tag", "expected TAG=RUN_DIR"), ("nosuch=" + str(tmp_path / "run"), "nosuch: no such run folder"),
                      (f"tag={tmp_path}", "has no progress.csv")]:
        out = subprocess.run([sys.executable, str(GEOMETRY), str(root), bad], capture_output=True, text=True)
        assert out.returncode == 2 and want in out.stderr, out.stderr
