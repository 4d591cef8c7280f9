#!/usr/bin/env python3
"""Replay a `hyar eval --trace` file through `hyar env replay` and check its episodes.

Each traced episode is played again from its initial state (`--init`) with its actions. The
script reports how many episodes end on the traced observation with the traced outcome, and,
for the particle envs (Catch Point, Hard Move), the agent-target distance at the end of every
episode that succeeded: a success is real when the replayed agent stands in the target disc.

    hyar eval --run runs/hard-move-8/hppo/seed0 --episodes 50 --trace trace.jsonl
    scripts/replay_trace.py --env hard-move --n 8 trace.jsonl
"""

import argparse
import json
import math
import subprocess
import sys


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trace", help="a file written by `hyar eval --trace`")
    ap.add_argument("--env", required=True, help="the env as `hyar env replay --env` takes it")
    ap.add_argument("--n", type=int, help="Hard Move's number of actuators")
    ap.add_argument("--hyar", default="target/release/hyar", help="the hyar binary (default: %(default)s)")
    a = ap.parse_args()

    base = [a.hyar, "env", "replay", "--env", a.env] + (["--n", str(a.n)] if a.n is not None else [])
    same = traced_wins = replayed_wins = 0
    distances = []
    with open(a.trace) as f:
        episodes = [json.loads(line) for line in f if line.strip()]
    for ep in episodes:
        actions = "".join(json.dumps(x) + "\n" for x in ep["actions"])
        out = subprocess.run(
            base + ["--init", json.dumps(ep["init"])], input=actions, capture_output=True, text=True
        )
        if out.returncode != 0:
            print(f"episode {ep['episode']}: replay failed: {out.stderr.strip()}", file=sys.stderr)
            return 1
        steps = [json.loads(line) for line in out.stdout.splitlines()][1 : len(ep["actions"]) + 1]
        last = steps[-1]
        same += last["obs"] == ep["final_obs"] and last["success"] == ep["success"]
        traced_wins += ep["success"]
        replayed_wins += last["success"]
        if last["success"] and len(last["obs"]) == 4:
            # Particle envs observe [vx, vy, target - agent].
            distances.append(math.hypot(last["obs"][2], last["obs"][3]))
    print(f"{len(episodes)} episodes; {same} replayed to the traced final observation and outcome")
    print(f"successes: {traced_wins} traced, {replayed_wins} replayed")
    if distances:
        print(
            f"agent-target distance at the end of the successes: max {max(distances):.4f}, "
            f"mean {sum(distances) / len(distances):.4f}"
        )
    return 0 if same == len(episodes) else 1


if __name__ == "__main__":
    sys.exit(main())
