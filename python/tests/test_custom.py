"""Training on a user's Gymnasium env: learning, the policy loaded back, an exact resume after
a kill, and typed errors for what cannot be trained on."""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import hyar
from reach_env import Reach

HERE = pathlib.Path(__file__).resolve().parent
EVALS = ["train.eval_every=400", "train.eval_episodes=50", "train.final_evals=3"]


def play(policy, env, episodes=50):
    env.reset(seed=123)
    wins = 0
    for _ in range(episodes):
        obs, _ = env.reset()
        while True:
            action = policy.act(obs)
            assert env.action_space.contains(action), action
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                wins += info["success"]
                break
    return wins / episodes


def random_success(episodes=500):
    env = Reach()
    env.reset(seed=0)
    env.action_space.seed(0)
    wins = 0
    for _ in range(episodes):
        env.reset()
        while True:
            _, _, term, trunc, info = env.step(env.action_space.sample())
            if term or trunc:
                wins += info["success"]
                break
    return wins / episodes


def test_pdqn_learns_a_gymnasium_env_and_its_policy_loads(tmp_path):
    out = tmp_path / "pdqn"
    final = hyar.train(Reach(), "pdqn", seed=0, steps=4000, out=out, set=EVALS, log_secs=0)
    assert (final["env"], final["algo"], final["metric"]) == ("reach", "pdqn", "success rate")
    random = random_success()
    assert random < 0.5 and final["score"] >= 0.8, (final["score"], random)
    policy = hyar.load(out, env=Reach())
    assert (policy.env, policy.algo, policy.total_steps) == ("reach", "pdqn", 4000)
    assert play(policy, Reach()) >= 0.8
    # Without the env, actions come in the agents' [-1, 1].
    k, params = hyar.load(out).act([1.0, 0.5])
    assert k in (0, 1) and all(np.all(np.abs(p) <= 1) for p in params)


def test_hyar_td3_trains_on_a_gymnasium_env(tmp_path):
    final = hyar.train(
        Reach(),
        "hyar-td3",
        seed=1,
        steps=1200,
        out=tmp_path / "td3",
        set=EVALS + ["hyar.warmup_episodes=50", "repr.pretrain_steps=50", "repr.lsc_samples=200"],
        log_secs=0,
        metric="return",
    )
    assert final["metric"] == "mean return" and final["total_steps"] == 1200
    assert (tmp_path / "td3" / "events.out.tfevents.hyar").exists()


def test_a_gymnasium_env_run_is_the_same_on_2_threads(tmp_path):
    # The env is stepped on the calling thread, the updates on the pool: the same run.
    cut = lambda p: [l.rsplit(",", 1)[0] for l in p.read_text().splitlines()]
    rows = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}"
        hyar.train(
            Reach(),
            "hyar-td3",
            seed=2,
            steps=600,
            out=out,
            set=EVALS + ["hyar.warmup_episodes=50", "repr.pretrain_steps=50", "repr.lsc_samples=200", "td3.hidden=64"],
            log_secs=0,
            threads=threads,
        )
        rows.append((cut(out / "eval.csv"), cut(out / "progress.csv")))
    assert rows[0] == rows[1]


RUN = textwrap.dedent(
    """
    import sys
    import hyar
    from reach_env import Reach
    hyar.train(Reach(), "hyar-td3", seed=3, steps=1500, out=sys.argv[1], log_secs=0, set=[
        "train.eval_every=250", "train.eval_episodes=5", "train.checkpoint_secs=0",
        "train.checkpoint_episodes=20", "hyar.warmup_episodes=30", "repr.pretrain_steps=50",
        "repr.lsc_samples=200", "repr.update_start_episode=40", "td3.hidden=32", "repr.hidden=32"])
    """
)


def test_a_killed_run_on_a_gymnasium_env_resumes_to_the_uninterrupted_curve(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(HERE))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run([sys.executable, "-c", RUN, str(whole)], env=env, check=True)
    child = subprocess.Popen([sys.executable, "-c", RUN, str(killed)], env=env)
    progress = killed / "progress.csv"
    t0 = time.time()
    while time.time() - t0 < 120:
        if progress.exists() and len(progress.read_text().splitlines()) > 50:
            break
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert not (killed / "final.json").exists(), "killed before the end"
    subprocess.run([sys.executable, "-c", RUN, str(killed)], env=env, check=True)
    cut = lambda p: [line.rsplit(",", 1)[0] for line in p.read_text().splitlines()]
    for f in ["progress.csv", "eval.csv"]:
        assert cut(whole / f) == cut(killed / f), f


class DiscreteOnly(gym.Env):
    action_space = spaces.Discrete(3)
    observation_space = spaces.Box(-1, 1, (2,))


class Unbounded(Reach):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.Tuple(
            (spaces.Discrete(1), spaces.Tuple((spaces.Box(-np.inf, np.inf, (1,)),)))
        )


class Unpicklable(Reach):
    def __init__(self):
        super().__init__()
        self.hook = lambda: None


class Raises(Reach):
    def step(self, action):
        if self.steps >= 3:
            raise RuntimeError("the simulator broke")
        return super().step(action)


@pytest.mark.parametrize(
    "env,message",
    [
        (DiscreteOnly(), "Tuple\\(\\(Discrete\\(K\\), Tuple"),
        (Unbounded(), "infinite bounds"),
        (Unpicklable(), "picklable"),
        (object(), "gymnasium.Env"),
    ],
)
def test_unsupported_envs_raise_type_error(tmp_path, env, message):
    with pytest.raises(TypeError, match=message):
        hyar.train(env, "pdqn", steps=100, out=tmp_path / "never", log_secs=0)
    assert not (tmp_path / "never").exists()


def test_a_raising_env_stops_the_run_with_its_message(tmp_path):
    with pytest.raises(ValueError, match="the simulator broke"):
        hyar.train(Raises(), "pdqn", steps=500, out=tmp_path / "r", set=EVALS, log_secs=0)


def test_gymnasium_only_options_are_refused_for_builtin_envs(tmp_path):
    with pytest.raises(TypeError, match="eval_env"):
        hyar.train("platform", "pdqn", eval_env=Reach(), out=tmp_path / "never", log_secs=0)
    with pytest.raises(ValueError, match="metric"):
        hyar.train(Reach(), "pdqn", metric="reward", out=tmp_path / "never", log_secs=0)
    assert not (tmp_path / "never").exists()
