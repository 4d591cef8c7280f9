#!/usr/bin/env python3
"""Critic health of short diagnosis runs, one line per run: the first env step whose episode-mean
critic loss passes 100 (a critic leaving the range of possible returns: no Catch Point or Hard Move
return exceeds about 20), the medians over the run's last 10k steps of the critic loss and of minus
the logged actor loss (for an actor-critic run, the mean Q(s, actor(s)) over the training calls, a
call that did not step the actor counting 0: halve-scaled under TD3's policy_freq 2), and the mean of
its last 5 evaluation scores.

usage: scripts/critic_summary.py ROOT [UPTO_STEPS] [--csv]
ROOT holds <variant>/seed<k>/ run directories (progress.csv, eval.csv); UPTO_STEPS cuts every log
there (to compare a long run's first steps with short ones)."""
import csv, glob, os, statistics, sys

args = [a for a in sys.argv[1:] if a != "--csv"]
as_csv = "--csv" in sys.argv
root, upto = args[0], (int(args[1]) if len(args) > 1 else None)
out = csv.writer(sys.stdout) if as_csv else None
if out:
    out.writerow(["variant", "seed", "steps", "first_loss_over_100", "critic_loss_median", "minus_actor_loss_median", "eval_last5"])
for vdir in sorted(glob.glob(os.path.join(root, "*"))):
    for sdir in sorted(glob.glob(os.path.join(vdir, "seed*"))):
        p = os.path.join(sdir, "progress.csv")
        if not os.path.exists(p):
            continue
        prog = [r for r in csv.DictReader(open(p)) if upto is None or int(r["total_steps"]) <= upto]
        evals = [e for e in csv.DictReader(open(os.path.join(sdir, "eval.csv"))) if upto is None or int(e["total_steps"]) <= upto]
        if not prog or not evals:
            continue
        end = int(prog[-1]["total_steps"])
        last = [r for r in prog if int(r["total_steps"]) > end - 10000 and r["critic_loss"]]
        loss = statistics.median(float(r["critic_loss"]) for r in last)
        q = statistics.median(-float(r["actor_loss"]) for r in last if r["actor_loss"])
        first = next((int(r["total_steps"]) for r in prog if r["critic_loss"] and float(r["critic_loss"]) > 100), None)
        score = statistics.mean(float(e["score"]) for e in evals[-5:])
        name, seed = os.path.basename(vdir), os.path.basename(sdir)
        if out:
            out.writerow([name, seed[4:], end, first if first is not None else "", f"{loss:.4g}", f"{q:.4g}", f"{score:.3f}"])
        else:
            print(f"{name:16s} {seed:6s} steps {end:7d} loss>100 at {str(first):>7s} critic {loss:10.3g} -actor {q:10.3g} eval {score:.3f}")
