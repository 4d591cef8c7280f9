"""Training from Python: a run directory as `hyar train` writes it, resumed when called again,
and typed errors for what it cannot take."""

import json

import numpy as np
import pytest

import hyar

SMALL = ["train.eval_every=200", "train.eval_episodes=3"]


def test_train_writes_a_run_directory(tmp_path):
    out = tmp_path / "run"
    final = hyar.train("hyar/Platform-v0", "pdqn", seed=2, steps=600, out=out, set=SMALL, log_secs=0)
    assert (final["env"], final["algo"], final["seed"], final["total_steps"]) == ("platform", "pdqn", 2, 600)
    assert final["evaluations"] == 3 and 0.0 <= final["score"] <= 1.0
    for f in ["config.toml", "progress.csv", "eval.csv", "final.json", "checkpoint.bin", "events.out.tfevents.hyar"]:
        assert (out / f).exists(), f
    assert json.loads((out / "final.json").read_text()) == final
    # Called again on the finished run: nothing is trained again, the same score comes back.
    again = hyar.train("platform", "pdqn", seed=2, steps=600, out=out, set=SMALL, log_secs=0)
    assert again["score"] == final["score"] and again["episodes"] == final["episodes"]


def test_the_same_seed_gives_the_same_run(tmp_path):
    a = hyar.train("goal", "hyar-td3", seed=1, steps=300, out=tmp_path / "a", set=SMALL + [
        "hyar.warmup_episodes=20", "repr.pretrain_steps=20", "repr.lsc_samples=100"], log_secs=0)
    b = hyar.train("goal", "hyar-td3", seed=1, steps=300, out=tmp_path / "b", set=SMALL + [
        "hyar.warmup_episodes=20", "repr.pretrain_steps=20", "repr.lsc_samples=100"], log_secs=0)
    cut = lambda p: [l.rsplit(",", 1)[0] for l in p.read_text().splitlines()]
    assert cut(tmp_path / "a" / "eval.csv") == cut(tmp_path / "b" / "eval.csv")
    assert a["score"] == b["score"]


def test_threads_give_the_same_run(tmp_path):
    cut = lambda p: [l.rsplit(",", 1)[0] for l in p.read_text().splitlines()]
    small = SMALL + ["hyar.warmup_episodes=20", "repr.pretrain_steps=20", "repr.lsc_samples=100", "td3.hidden=64"]
    runs = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}"
        final = hyar.train("goal", "hyar-td3", seed=4, steps=400, out=out, set=small, log_secs=0, threads=threads)
        runs.append((cut(out / "eval.csv"), cut(out / "progress.csv"), final["score"]))
    assert runs[0] == runs[1]


def test_profiles_and_overrides_reach_the_config(tmp_path):
    out = tmp_path / "paper"
    hyar.train("platform", "hppo", steps=400, out=out, profile="paper", set=SMALL + ["hppo.hidden=16"], log_secs=0)
    text = (out / "config.toml").read_text()
    assert "hidden = 16" in text


@pytest.mark.parametrize(
    "kwargs,error,message",
    [
        ({"env": "pong"}, ValueError, "unknown env"),
        ({"env": "platform", "algo": "sac"}, ValueError, "sac"),
        ({"env": "platform", "set": ["train.total_steps=0"]}, ValueError, "total_steps"),
        ({"env": "platform", "set": ["nosuch.key=1"]}, ValueError, "nosuch"),
        ({"env": "platform", "profile": "nosuch"}, ValueError, "nosuch"),
        ({"env": "platform", "steps": 0}, ValueError, "steps=0"),
        ({"env": "platform", "seed": -1}, ValueError, "seed=-1"),
        ({"env": "platform", "set": "train.total_steps=5"}, TypeError, "list"),
        ({"env": "hyar/HardMove-v0"}, ValueError, "hard-move-4"),
        ({"env": "platform", "threads": 0}, ValueError, "threads=0"),
        ({"env": "platform", "threads": True}, ValueError, "threads=True"),
    ],
)
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path, kwargs, error, message):
    out = tmp_path / "never"
    with pytest.raises(error, match=message):
        hyar.train(out=out, log_secs=0, **kwargs)
    assert not out.exists()


def test_ctrl_c_stops_a_run_with_its_checkpoint_and_train_resumes_it(tmp_path):
    """SIGINT (Ctrl-C) reaches Python while the Rust loop trains: KeyboardInterrupt, the
    checkpoint saved; training again resumes and finishes."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    # The child first installs Python's own Ctrl-C handler, as an interactive Python has it: a
    # suite started in the background by a non-interactive shell (`make test &`, nohup) inherits
    # SIGINT ignored, Python then keeps it ignored, and the child trained on to exit 0.
    code = (
        "import signal, sys, hyar; "
        "signal.signal(signal.SIGINT, signal.default_int_handler); "
        "hyar.train('platform', 'pdqn', seed=1, steps=20000, out=sys.argv[1], "
        "set=['train.eval_every=5000', 'train.eval_episodes=2'], log_secs=0)"
    )
    child = subprocess.Popen([sys.executable, "-c", code, str(out)], stderr=subprocess.PIPE, text=True)
    progress = out / "progress.csv"
    t0 = time.time()
    while time.time() - t0 < 60 and not (progress.exists() and len(progress.read_text().splitlines()) > 200):
        time.sleep(0.01)
    lines = len(progress.read_text().splitlines()) if progress.exists() else 0
    sent = time.time() - t0
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    waited = f"SIGINT sent after {sent:.1f} s at {lines} progress lines; child stderr: {err}"
    assert child.returncode != 0 and "KeyboardInterrupt" in err, waited
    assert (out / "checkpoint.bin").exists() and not (out / "final.json").exists()
    final = hyar.train("platform", "pdqn", seed=1, steps=20000, out=out,
                       set=["train.eval_every=5000", "train.eval_episodes=2"], log_secs=0)
    assert final["total_steps"] == 20000
    episodes = [int(line.split(",")[0]) for line in progress.read_text().splitlines()[1:]]
    assert episodes == list(range(1, len(episodes) + 1)), "the resumed log repeats or skips episodes"


def test_a_hyar_policy_gives_its_latent_action_and_others_refuse(tmp_path):
    small = SMALL + ["hyar.warmup_episodes=20", "repr.pretrain_steps=20", "repr.lsc_samples=100"]
    out = tmp_path / "hyar"
    hyar.train("goal", "hyar-td3", seed=0, steps=300, out=out, set=small, log_secs=0)
    policy = hyar.load(out)
    obs = [0.1 * i for i in range(17)]
    lat = policy.latent(obs)
    assert set(lat) == {"k", "e", "z", "delta_hat"}
    # Goal: d1 = d2 = 6 (the CODE's), 17 observations, 3 discrete actions.
    assert lat["e"].shape == (6,) and lat["z"].shape == (6,) and lat["delta_hat"].shape == (17,)
    assert lat["e"].dtype == np.float32 and np.all(np.abs(lat["e"]) <= 1) and np.all(np.abs(lat["z"]) <= 1)
    assert np.all(np.isfinite(lat["delta_hat"]))
    k, _ = policy.act(obs)
    assert lat["k"] == k
    # Greedy and side-effect free: asking again gives the same latent action.
    again = policy.latent(obs)
    assert again["k"] == lat["k"] and np.array_equal(again["z"], lat["z"])
    with pytest.raises(ValueError, match="17 finite values"):
        policy.latent(obs[:5])
    base = tmp_path / "pdqn"
    hyar.train("goal", "pdqn", seed=0, steps=200, out=base, set=SMALL, log_secs=0)
    with pytest.raises(ValueError, match="no latent actions"):
        hyar.load(base).latent(obs)


def test_fork_continues_a_run_under_a_changed_schedule_and_refuses_fixed_settings(tmp_path):
    small = SMALL + ["hyar.warmup_episodes=20", "repr.pretrain_steps=20", "repr.lsc_samples=100"]
    source = tmp_path / "source"
    keep = ["train.keep_checkpoint_every=200"]
    hyar.train("goal", "hyar-td3", seed=3, steps=400, out=source, set=small + keep, log_secs=0)
    files = lambda d: {str(p.relative_to(d)): p.read_bytes() for p in d.rglob("*") if p.is_file() and p.name != "lock"}
    before = files(source)
    final, record = hyar.fork(source, tmp_path / "fork", steps=800, set=["hyar.sigma_end=0.05"], log_secs=0)
    assert (final["total_steps"], final["evaluations"]) == (800, 4)
    assert record["at_step"] == 400 and record["from"] == str(source.resolve())
    assert [(c["key"], c["from"], c["to"]) for c in record["changes"]] == [
        ("hyar.sigma_end", "0.1", "0.05"),
        ("train.total_steps", "400", "800"),
    ]
    assert json.loads((tmp_path / "fork" / "fork.json").read_text()) == record
    cut = lambda p: [l.rsplit(",", 1)[0] for l in p.read_text().splitlines()]
    assert cut(tmp_path / "fork" / "eval.csv")[:3] == cut(source / "eval.csv")
    # From the checkpoint kept at step 200, nothing changed: the source's own evaluations.
    _, record = hyar.fork(source, tmp_path / "at200", at=200, log_secs=0)
    assert record["kept"] == 200 and record["at_step"] >= 200 and record["changes"] == []
    assert cut(tmp_path / "at200" / "eval.csv") == cut(source / "eval.csv")
    # A learner rate from step 200 on: recorded, and the rows after the fork are another run's.
    assert "td3.critic_lr" in hyar.FORKABLE and "repr.update_every_episodes" in hyar.FORKABLE
    _, record = hyar.fork(source, tmp_path / "lr", at=200, set=["td3.critic_lr=0.001"], log_secs=0)
    assert [(c["key"], c["from"], c["to"]) for c in record["changes"]] == [("td3.critic_lr", "0.0003", "0.001")]
    assert cut(tmp_path / "lr" / "eval.csv") != cut(source / "eval.csv")
    assert files(source) == before
    with pytest.raises(ValueError, match="ddpg.critic_lr: is a setting hyar-td3 does not read"):
        hyar.fork(source, tmp_path / "bad", steps=800, set=["ddpg.critic_lr=0.002"], log_secs=0)
    with pytest.raises(ValueError, match="kept no checkpoint at step 300: it keeps those at steps 0, 200, 400"):
        hyar.fork(source, tmp_path / "bad", at=300, log_secs=0)
    for at in (-1, 1.5, True):
        with pytest.raises(ValueError, match="at="):
            hyar.fork(source, tmp_path / "bad", at=at, log_secs=0)
    with pytest.raises(ValueError, match="td3.hidden"):
        hyar.fork(source, tmp_path / "bad", steps=800, set=["td3.hidden=64"], log_secs=0)
    with pytest.raises(ValueError, match="train.total_steps"):
        hyar.fork(source, tmp_path / "bad", log_secs=0)
    assert not (tmp_path / "bad").exists()
