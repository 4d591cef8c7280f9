"""Speed of the Python side (docs/performance.md): env steps per second through the Gymnasium
binding for every env, and the per-step cost of training on an env called from Python against
the same simulator called from Rust. Medians over repeats.

    python python/bench/speed.py [--repeats 5] [--steps 20000]
"""

import argparse
import shutil
import statistics
import tempfile
import time

import gymnasium as gym
import numpy as np

import hyar

ENVS = [
    ("hyar/Platform-v0", {}),
    ("hyar/Goal-v0", {}),
    ("hyar/HardGoal-v0", {}),
    ("hyar/CatchPoint-v0", {}),
    ("hyar/HardMove-v0", {"n": 4}),
    ("hyar/HardMove-v0", {"n": 10}),
]


def env_speed(env_id, kwargs, steps, repeats):
    env = gym.make(env_id, **kwargs).unwrapped
    rng = np.random.default_rng(0)
    actions = []
    for _ in range(1000):
        k = int(rng.integers(env.action_space[0].n))
        actions.append((k, tuple(rng.uniform(-1, 1, b.shape) for b in env.action_space[1])))
    rates = []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for i in range(steps):
            _, _, term, trunc, _ = env.step(actions[i % 1000])
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def train_cost(steps, repeats):
    """Microseconds per env step of a PDQN run on Platform: the built-in env (Rust calls Rust)
    against the same env handed over as a Gymnasium env (Rust calls Python calls Rust)."""
    common = ["train.eval_episodes=1", "pdqn.learning_starts=1000000"]
    out = {"rust": [], "python": []}
    for _ in range(repeats):
        for side in out:
            d = tempfile.mkdtemp()
            env = "platform" if side == "rust" else gym.make("hyar/Platform-v0").unwrapped
            set_ = common + [f"train.eval_every={steps}"]
            t0 = time.perf_counter()
            hyar.train(env, "pdqn", steps=steps, out=d, set=set_, log_secs=0)
            out[side].append((time.perf_counter() - t0) / steps * 1e6)
            shutil.rmtree(d)
    return {k: statistics.median(v) for k, v in out.items()}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--steps", type=int, default=20000)
    a = p.parse_args()
    print("env, steps/s through the Gymnasium binding (median of %d x %d steps)" % (a.repeats, a.steps))
    for env_id, kw in ENVS:
        r = env_speed(env_id, kw, a.steps, a.repeats)
        label = env_id + ("" if not kw else f" n={kw['n']}")
        print(f"{label}: {r:,.0f} steps/s ({1e6 / r:.2f} us/step)")
    c = train_cost(a.steps // 4, a.repeats)
    print(
        f"PDQN on Platform, no learning updates: {c['rust']:.2f} us/step with the Rust env, "
        f"{c['python']:.2f} us/step through Python (+{c['python'] - c['rust']:.2f} us)"
    )


if __name__ == "__main__":
    main()
