"""The Gymnasium envs: registration, the env checker, trajectories equal to the Rust envs',
seeding, explicit initial states, and bad actions refused without a change."""

import json
import subprocess

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hyar

CASES = [
    ("hyar/Platform-v0", {}, "platform"),
    ("hyar/Goal-v0", {}, "goal"),
    ("hyar/HardGoal-v0", {}, "hard-goal"),
    ("hyar/CatchPoint-v0", {}, "catch-point"),
    ("hyar/HardMove-v0", {"n": 4}, "hard-move-4"),
    ("hyar/HardMove-v0", {"n": 6}, "hard-move-6"),
    ("hyar/HardMove-v0", {"n": 8}, "hard-move-8"),
    ("hyar/HardMove-v0", {"n": 10}, "hard-move-10"),
]


def replay(hyar_bin, name, seed, lines):
    """`hyar env replay --env NAME --seed SEED` over the JSON action lines: its records, the
    Rust env's own steps and resets."""
    out = subprocess.run(
        [hyar_bin, "env", "replay", "--env", name, "--seed", str(seed)],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines()]


def random_action(env, rng):
    k = int(rng.integers(env.action_space[0].n))
    params = tuple(rng.uniform(-1, 1, box.shape) for box in env.action_space[1])
    return k, params


@pytest.mark.parametrize("env_id,kwargs,name", CASES)
def test_registered_and_passes_the_env_checker(env_id, kwargs, name):
    env = gym.make(env_id, **kwargs)
    assert env.unwrapped.name == name
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) == {"initial_state"}


@pytest.mark.parametrize("env_id,kwargs,name", CASES)
def test_trajectories_equal_the_rust_envs(env_id, kwargs, name, hyar_bin):
    """Several hundred steps (across episodes) from seed 7 against `hyar env replay --seed 7`,
    which steps the Rust env: every observation, reward and flag identical."""
    env = gym.make(env_id, **kwargs).unwrapped
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=7)
    ours = [("reset", obs.tolist())]
    lines = []
    for _ in range(400):
        k, params = random_action(env, rng)
        lines.append(json.dumps({"k": k, "x": params[k].tolist()}))
        obs, r, term, trunc, info = env.step((k, params))
        ours.append(("step", obs.tolist(), r, term, trunc, info["success"]))
        if term or trunc:
            obs, _ = env.reset()
            ours.append(("reset", obs.tolist()))
    theirs = []
    for rec in replay(hyar_bin, name, 7, lines):
        if rec.get("reset"):
            theirs.append(("reset", rec["obs"]))
        else:
            theirs.append(("step", rec["obs"], rec["reward"], rec["terminated"], rec["truncated"], rec["success"]))
    assert len(ours) == len(theirs) > 400
    assert ours == theirs
    assert sum(1 for e in ours if e[0] == "reset") > 1, "the run should span several episodes"


def test_seeding_repeats_and_differs():
    env = gym.make("hyar/HardMove-v0", n=4)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # Unseeded resets draw new episodes.
    d, _ = env.reset()
    e, _ = env.reset()
    assert not np.array_equal(d, e)


def test_explicit_initial_state():
    env = gym.make("hyar/CatchPoint-v0").unwrapped
    init = {"agent": [0.1, -0.2], "target": [0.5, 0.5]}
    _, info = env.reset(seed=0, options={"init": init})
    assert info["initial_state"] == init
    # The next reset without options is random again.
    _, info = env.reset()
    assert info["initial_state"] != init
    goal = gym.make("hyar/Goal-v0").unwrapped
    _, info = goal.reset(options={"init": {"y0": 5.0}})
    assert info["initial_state"] == {"y0": 5.0}
    with pytest.raises(ValueError, match="y0"):
        env.reset(options={"init": {"y0": 1.0}})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"start": 1})


def test_env_options():
    a = gym.make("hyar/Platform-v0", noise_free=True).unwrapped
    b = gym.make("hyar/Platform-v0", noise_free=True).unwrapped
    a.reset(seed=0)
    b.reset(seed=99)
    act = (0, (np.array([0.3]), np.array([0.0]), np.array([0.0])))
    assert np.array_equal(a.step(act)[0], b.step(act)[0]), "noise-free steps do not depend on the seed"
    short = gym.make("hyar/HardMove-v0", n=4, max_steps=3).unwrapped
    short.reset(seed=0)
    stop = (0, tuple(np.zeros(1) for _ in range(16)))
    flags = [short.step(stop)[3] for _ in range(3)]
    assert flags == [False, False, True]
    with pytest.raises(ValueError, match="n="):
        hyar.HyarEnv("hard-move")
    with pytest.raises(ValueError, match="paper_ten_segments"):
        hyar.HyarEnv("goal", paper_ten_segments=True)
    with pytest.raises(ValueError, match="unknown env"):
        hyar.HyarEnv("pong")


BAD = [
    ((3, ()), "out of range"),
    ((-1, ()), "out of range"),
    ((0, (np.array([1.5]), np.array([0.0]), np.array([0.0]))), "must be finite and in \\[-1, 1\\]"),
    ((0, (np.array([np.nan]), np.array([0.0]), np.array([0.0]))), "must be finite"),
    ((0, (np.array([0.1, 0.2]), np.array([0.0]), np.array([0.0]))), "takes 1 parameter"),
    ((0.5, ()), "k is 0.5"),
    ("run", "an action is \\(k, params\\)"),
    ((0, ()), "params\\[0\\] is missing"),
]


@pytest.mark.parametrize("action,message", BAD)
def test_a_bad_action_raises_and_changes_nothing(action, message):
    env = gym.make("hyar/Platform-v0").unwrapped
    twin = gym.make("hyar/Platform-v0").unwrapped
    env.reset(seed=5)
    twin.reset(seed=5)
    good = (1, (np.array([0.0]), np.array([0.4]), np.array([0.0])))
    env.step(good)
    twin.step(good)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    # The refused action left no trace: the next steps equal the twin's.
    for _ in range(3):
        a, b = env.step(good), twin.step(good)
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        if a[2] or a[3]:
            break


def test_stepping_after_the_end_raises():
    env = gym.make("hyar/Goal-v0").unwrapped
    env.reset(seed=0)
    shoot = (1, (np.zeros(2), np.array([0.0]), np.array([0.0])))
    while True:
        _, _, term, trunc, _ = env.step(shoot)
        if term or trunc:
            break
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(shoot)


@pytest.mark.parametrize("env_id,kwargs,name", [c for c in CASES if c[2] in ("platform", "goal", "hard-goal")])
def test_raw_units_equal_the_rust_envs_raw_steps(env_id, kwargs, name, hyar_bin):
    """RawUnits on Platform, Goal and Hard Goal against `hyar env replay`'s {"raw": [v]},
    which steps the Rust env's raw entry points (step_raw, kick_to_raw, shoot_raw)."""
    env = hyar.RawUnits(gym.make(env_id, **kwargs))
    rng = np.random.default_rng(2)
    obs, _ = env.reset(seed=11)
    ours, lines = [obs], []
    for _ in range(300):
        k = int(rng.integers(env.action_space[0].n))
        params = tuple(rng.uniform(b.low, b.high) for b in env.action_space[1])
        lines.append(json.dumps({"k": k, "raw": [float(params[k][0])]}))
        obs, r, term, trunc, _ = env.step((k, params))
        ours.append(obs)
        if term or trunc:
            obs, _ = env.reset()
            ours.append(obs)
    theirs = [np.array(rec["obs"]) for rec in replay(hyar_bin, name, 11, lines)]
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_raw_units_spaces_and_errors():
    cp = hyar.RawUnits(gym.make("hyar/CatchPoint-v0"))
    assert np.allclose([cp.action_space[1][0].low[0], cp.action_space[1][0].high[0]], [-np.pi, np.pi])
    hm = hyar.RawUnits(gym.make("hyar/HardMove-v0", n=4))
    assert all(b.low[0] == -2.0 and b.high[0] == 2.0 for b in hm.action_space[1])
    pf = hyar.RawUnits(gym.make("hyar/Platform-v0"))
    assert [b.high[0] for b in pf.action_space[1]] == [30.0, 720.0, 430.0]
    pf.reset(seed=0)
    # A raw step equals the [-1, 1] step it maps to.
    twin = gym.make("hyar/Platform-v0").unwrapped
    twin.reset(seed=0)
    a = pf.step((2, (np.zeros(1), np.zeros(1), np.array([215.0]))))
    b = twin.step((2, (np.zeros(1), np.zeros(1), np.array([0.0]))))
    assert np.array_equal(a[0], b[0])
    with pytest.raises(ValueError, match="raw parameter 0 of action 0 is 31.0"):
        pf.step((0, (np.array([31.0]), np.zeros(1), np.zeros(1))))
    with pytest.raises(TypeError, match="hyar env"):
        hyar.RawUnits(gym.make("CartPole-v1"))


def test_envs_pickle_and_copy_exactly():
    import copy
    import pickle

    env = gym.make("hyar/HardMove-v0", n=6).unwrapped
    env.reset(seed=4)
    act = (5, tuple(np.full(1, 0.3) for _ in range(64)))
    env.step(act)
    for copier in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        twin = copier(env)
        for _ in range(5):
            a, b = env.step(act), twin.step(act)
            assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
            if a[2] or a[3]:
                env.reset()
                twin.reset()
        # The copies' noise streams go on as the original's does: the next episodes agree too.
        assert np.array_equal(env.reset()[0], twin.reset()[0])
