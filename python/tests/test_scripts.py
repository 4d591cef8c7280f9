"""The analysis scripts: windows.py (a run's figures per window of env steps, as results/README.md
quotes them), geometry_summary.py (the embedding geometry along runs), short_protocol.py (how an
early window ranks runs against the end of training), core_hours.py (the compute behind the runs) and
breaks.py (where a run breaks and whether it comes back)."""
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
    # Once the summary holds a run's success columns, a later call without its logs (gone with the
    # machine the run was on) keeps them, checkpoint by checkpoint; a new checkpoint gets none.
    assert subprocess.run([sys.executable, str(GEOMETRY), str(root), f"tag={tmp_path / 'run'}"]).returncode == 0
    g = json.loads((root / "tag" / "geometry-100.json").read_text())
    (root / "tag" / "geometry-150.json").write_text(json.dumps({**g, "total_steps": 150}))
    out = subprocess.run([sys.executable, str(GEOMETRY), str(root), "--out", "-"], capture_output=True, text=True)
    rows = list(csv.DictReader(out.stdout.splitlines()))
    assert [(r["total_steps"], r["exploring_success_last_50k"], r["greedy_success_last_50k"]) for r in rows] == [
        ("60", "0.000", "0.200"), ("100", "0.500", "0.400"), ("150", "", "")]
    for bad, want in [("tag", "expected TAG=RUN_DIR"), ("nosuch=" + str(tmp_path / "run"), "nosuch: no such run folder"),
                      (f"tag={tmp_path}", "has no progress.csv")]:
        out = subprocess.run([sys.executable, str(GEOMETRY), str(root), bad], capture_output=True, text=True)
        assert out.returncode == 2 and want in out.stderr, out.stderr


SHORT = SCRIPT.parent / "short_protocol.py"


def write_full_run(d: Path, env, algo, seed, evals, fork=False):
    """A finished run at `env`'s paper budget: config.toml, eval.csv, final.json (and fork.json)."""
    budget = {"goal": 300_000}.get(env, 1_000_000)
    write_run(d, [(int(f * budget), s) for f, s in evals], [])
    (d / "config.toml").write_text(f'env = "{env}"\nalgo = "{algo}"\nseed = {seed}\n\n[train]\ntotal_steps = {budget}\n')
    (d / "final.json").write_text("{}")
    if fork:
        (d / "fork.json").write_text("{}")


def test_short_protocol_counts_the_pairs_an_early_window_ranks_as_the_last_10_percent(tmp_path):
    # Hard Move 8: the CODE's seeds 0 and 1 and a profile's seed 0. At 20 % of the budget the
    # profile's seed 0 is behind the CODE's seed 0, at the end ahead (a slower rise, no decline):
    # the 20 % window gets that pair wrong and the two pairs with the CODE's seed 1 right.
    hm = [
        ("code/s0", 0, [(0.2, 0.9), (0.5, 0.9), (1.0, 0.7)]),
        ("code/s1", 1, [(0.2, 0.1), (0.5, 0.3), (1.0, 0.3)]),
        ("profile/s0", 0, [(0.2, 0.6), (0.5, 0.9), (1.0, 0.9)]),
    ]
    for name, seed, evals in hm:
        write_full_run(tmp_path / name, "hard-move-8", "hyar-td3", seed, evals)
    # Left out: a fork (its log begins with its source's rows), a run short of the paper's budget
    # (Goal at 30k steps), a tie at the end (both 0.5), and an algorithm not asked for.
    write_full_run(tmp_path / "fork", "hard-move-8", "hyar-td3", 0, [(0.2, 0.0), (1.0, 1.0)], fork=True)
    short = tmp_path / "short"
    write_run(short, [(30000, 1.0)], [])
    (short / "config.toml").write_text('env = "goal"\nalgo = "hyar-td3"\nseed = 0\n\n[train]\ntotal_steps = 30000\n')
    (short / "final.json").write_text("{}")
    write_full_run(tmp_path / "g0", "goal", "hyar-td3", 0, [(0.2, 0.1), (1.0, 0.5)])
    write_full_run(tmp_path / "g1", "goal", "hyar-td3", 1, [(0.2, 0.9), (1.0, 0.52)])
    write_full_run(tmp_path / "other", "hard-move-8", "hppo", 0, [(0.2, 0.0), (1.0, 1.0)])
    code, out, err = run_short(tmp_path, "--at", "0.2,0.5", "--algos", "hyar-td3")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "| env | algorithm | runs | pairs | agree at 20% | agree at 50% |"
    # At 50 %: code/s0 and profile/s0 tie (0.9, 0.9): not agreeing; the other two pairs agree.
    assert "| hard-move-8 | hyar-td3 | 3 | 3 | 2/3 (same seed 0/1) | 2/3 (same seed 0/1) |" in lines
    assert not any(l.startswith("| goal |") or "hppo" in l for l in lines)
    assert lines[-1] == "| all | | 5 | 3 | 2/3 (same seed 0/1) | 2/3 (same seed 0/1) |"


def test_short_protocol_refuses_a_missing_directory_and_a_window_outside_the_budget(tmp_path):
    code, _, err = run_short(tmp_path / "nope")
    assert code == 2 and "no such directory" in err and "nope" in err
    code, _, err = run_short(tmp_path, "--at", "0.05")
    assert code == 2 and "--at 0.05: each fraction must lie in [0.1, 0.9]" in err


def run_short(*args):
    out = subprocess.run([sys.executable, str(SHORT), *map(str, args)], capture_output=True, text=True)
    return out.returncode, out.stdout, out.stderr


CORE_HOURS = SCRIPT.parent / "core_hours.py"


def write_costed_run(d: Path, algo, seed, evals, final_wall=None, fork_at=None):
    """A run directory with eval.csv rows (step, wall_s), its config, a final.json when final_wall
    is given (finished) and a fork record when fork_at is."""
    d.mkdir(parents=True)
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["total_steps", "episode", "score", "mean_return", "success_rate", "mean_length", "train_return_last100", "wall_s"])
        for step, wall in evals:
            w.writerow([step, 0, 0.5, 0, 0.5, 0, 0, wall])
    (d / "config.toml").write_text(f'env = "goal"\nalgo = "{algo}"\nseed = {seed}\n\n[train]\ntotal_steps = 200\n')
    if final_wall is not None:
        (d / "final.json").write_text(f'{{"total_steps": {evals[-1][0]}, "wall_s": {final_wall}}}')
    if fork_at is not None:
        (d / "fork.json").write_text(f'{{"from": "src", "at_step": {fork_at}}}')


def test_core_hours_counts_each_run_once_by_purpose_and_a_fork_for_its_own_steps(tmp_path):
    evals = [(100, 1000.0), (200, 3500.0)]
    # A Table 2 run (3600 s) and its copy kept in a check: counted once, under runs/.
    write_costed_run(tmp_path / "runs/goal/hyar-td3/seed0", "hyar-td3", 0, evals, final_wall=3600.0)
    write_costed_run(tmp_path / "checks/copy/seed0", "hyar-td3", 0, evals, final_wall=3600.0)
    # A profile's run (2 h), a baseline (0.5 h) and a run stopped early (its last row: 1800 s).
    write_costed_run(tmp_path / "runs/twin-critic/goal/hyar-ddpg/seed1", "hyar-ddpg", 1, evals, final_wall=7200.0)
    write_costed_run(tmp_path / "runs/goal/pdqn/seed0", "pdqn", 0, evals, final_wall=1800.0)
    write_costed_run(tmp_path / "checks/stopped/seed2", "hyar-td3", 2, [(100, 900.0), (150, 1800.0)])
    # A fork at step 120 of a source whose row at 100 says 1000 s: it adds 4600 - 1000 s.
    write_costed_run(tmp_path / "checks/forks/f", "hyar-td3", 0, [(100, 1000.0), (200, 4000.0)], 4600.0, fork_at=120)
    # The mutation pass's records are not runs.
    write_costed_run(tmp_path / "mutants/x", "hyar-td3", 5, evals, final_wall=36000.0)
    out = subprocess.run([sys.executable, str(CORE_HOURS), str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[2] == "| Table 2 (CODE defaults) | 1 | 1.0 | 1 | 0.5 |"
    assert lines[3] == "| profile twin-critic | 1 | 2.0 | 0 | 0.0 |"
    assert "| diagnosis (checks/forks) | 1 | 1.0 | 0 | 0.0 |" in lines
    assert "| diagnosis (checks/stopped) | 1 | 0.5 | 0 | 0.0 |" in lines
    assert not any("checks/copy" in l or "mutants" in l for l in lines)
    assert lines[-1] == "| all | 4 | 4.5 | 1 | 0.5 |"


def test_core_hours_refuses_a_missing_directory(tmp_path):
    out = subprocess.run([sys.executable, str(CORE_HOURS), str(tmp_path / "nope")], capture_output=True, text=True)
    assert out.returncode == 2 and "no such directory" in out.stderr and "nope" in out.stderr


BREAKS = SCRIPT.parent / "breaks.py"


def test_breaks_finds_the_first_fall_under_a_share_of_the_best_so_far_and_the_return(tmp_path):
    # Windows of 100 steps, greedy means 0.2, 0.8, 0.9, 0.4, 0.6, 0.85, 1.0: under 0.6 x 0.9 first at
    # the fourth (0.4; the fifth's 0.6 is not a new break), back (>= 0.9 x the 0.9 before the break,
    # not x the run's best 1.0) at the sixth.
    scores = [0.2, 0.8, 0.9, 0.4, 0.6, 0.85, 1.0]
    evals = [(100 * (i + 1) - 50, s) for i, s in enumerate(scores)] + [(100 * (i + 1), s) for i, s in enumerate(scores)]
    write_run(tmp_path / "broken", sorted(evals), [])
    # One that never reaches the peak a break needs: no break, however it falls.
    write_run(tmp_path / "flat", [(100, 0.5), (200, 0.1)], [])
    out = subprocess.run([sys.executable, str(BREAKS), tmp_path / "broken", tmp_path / "flat", "--every", "100", "--csv"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    broken, flat = csv.DictReader(out.stdout.splitlines())
    assert (broken["best"], broken["best_before_break"], broken["break"], broken["break_score"]) == ("1.000", "0.900", "300-400", "0.400")
    assert (broken["back"], broken["last"]) == ("500-600", "1.000")
    assert (flat["best"], flat["break"], flat["back"], flat["last"]) == ("0.500", "", "", "0.100")
    out = subprocess.run([sys.executable, str(BREAKS), tmp_path / "broken", "--every", "100", "--back", "0.95"], capture_output=True, text=True)
    assert "best 1.000  break at 300-400 to 0.400 (best before 0.900), back at 600-700  last 1.000" in out.stdout
    out = subprocess.run([sys.executable, str(BREAKS), tmp_path / "flat", "--every", "100", "--min-peak", "0.5"], capture_output=True, text=True)
    assert "break at 100-200 to 0.100 (best before 0.500), not back" in out.stdout
    # A window without an evaluation is skipped, not miscounted: the break is named by its own window.
    write_run(tmp_path / "gappy", [(100, 0.9), (300, 0.1)], [])
    out = subprocess.run([sys.executable, str(BREAKS), tmp_path / "gappy", "--every", "100"], capture_output=True, text=True)
    assert "break at 200-300 to 0.100 (best before 0.900), not back" in out.stdout, out.stdout


def test_breaks_refuses_shares_outside_one_and_what_is_not_a_run(tmp_path):
    write_run(tmp_path / "r", [(100, 0.5)], [])
    for args, msg in [(["--drop", "0"], "--drop must be in (0, 1], got 0.0"), (["--back", "1.5"], "--back must be in (0, 1], got 1.5"), (["--every", "0"], "--every must be positive, got 0")]:
        out = subprocess.run([sys.executable, str(BREAKS), tmp_path / "r", *args], capture_output=True, text=True)
        assert out.returncode == 2 and msg in out.stderr
    out = subprocess.run([sys.executable, str(BREAKS), tmp_path], capture_output=True, text=True)
    assert out.returncode == 2 and "has no eval.csv: not a run directory" in out.stderr
