"""hyar: HyAR (Li et al., ICLR 2022) and its baselines, in Rust, from Python.

- ``gymnasium.make("hyar/Platform-v0")`` (also ``Goal``, ``HardGoal``, ``CatchPoint`` and
  ``HardMove-v0`` with ``n=``): the paper's benchmarks, stepped by the Rust simulators.
- :func:`train`: one run of any of the ten algorithms on a built-in env or on any Gymnasium
  env with a ``Tuple((Discrete(K), Tuple((Box, ...))))`` action space, written to a run
  directory as ``hyar train`` writes it (config.toml, progress.csv, eval.csv, final.json,
  checkpoint, TensorBoard events); it resumes from the directory's checkpoint when called again.
- :func:`fork`: a run's checkpoint continued in a new directory under a larger budget, other
  evaluation settings or another HyAR exploration schedule (``hyar fork``).
- :func:`load`: a finished (or checkpointed) run's policy, ``act(obs) -> (k, params)``.
"""

from __future__ import annotations

import json
import operator
import os
from pathlib import Path
from typing import Iterable, Optional, Union

import copy

import gymnasium as gym
import numpy as np

from . import _hyar
from .custom import Adapter, check_space, env_name
from .envs import ENV_IDS, HyarEnv, RawUnits

__version__ = _hyar.__version__
__all__ = ["HyarEnv", "RawUnits", "ENV_IDS", "train", "fork", "load", "Policy", "ALGOS", "FORKABLE"]

#: The settings ``fork`` may change (``set=["key=value"]``), as dotted keys.
FORKABLE = tuple(_hyar.FORKABLE)

#: The algorithms, by the names ``hyar train --algo`` takes.
ALGOS = (
    "hyar-td3",
    "hyar-ddpg",
    "pdqn",
    "pdqn-td3",
    "mpdqn",
    "paddpg",
    "patd3",
    "hhqn",
    "hhqn-td3",
    "hppo",
)

for _id, _name in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="hyar.envs:HyarEnv", kwargs={"name": _name})


def _builtin_name(env: str) -> str:
    if env in ENV_IDS:
        return ENV_IDS[env]
    return env


def _overrides(set: Iterable[str], steps: Optional[int]) -> list:
    """``set=`` and ``steps=`` as the ``key=value`` overrides the Rust side takes."""
    if isinstance(set, str):
        raise TypeError("set= takes a list of 'key=value' strings, not one string")
    overrides = [str(s) for s in set]
    if steps is not None:
        if int(steps) < 1:
            raise ValueError(f"steps={steps} must be at least 1")
        overrides.append(f"train.total_steps={int(steps)}")
    return overrides


def _step(at) -> int:
    """``at=`` as a step count: any int >= 0 (numpy's too), not a bool or a float."""
    if not isinstance(at, bool):
        try:
            step = operator.index(at)
        except TypeError:
            step = -1
        if step >= 0:
            return step
    raise ValueError(f"at={at!r} must be a step count (an int >= 0)")


def _check_threads(threads) -> None:
    if isinstance(threads, bool) or int(threads) < 1:
        raise ValueError(f"threads={threads!r} must be a positive int")


def train(
    env: Union[str, "gym.Env"],
    algo: str = "hyar-td3",
    *,
    seed: int = 0,
    steps: Optional[int] = None,
    out: Union[str, os.PathLike, None] = None,
    profile: Optional[str] = None,
    set: Iterable[str] = (),
    log_secs: float = 60.0,
    eval_env: Optional["gym.Env"] = None,
    name: Optional[str] = None,
    metric: str = "success",
    threads: int = 1,
) -> dict:
    """Train ``algo`` on ``env`` and return the run's final.json as a dict.

    Args:
        env: a built-in env, by Gymnasium id (``"hyar/Goal-v0"``) or by the CLI's name
            (``"goal"``, ``"hard-move-8"``); or any ``gymnasium.Env`` whose action space is
            ``Tuple((Discrete(K), Tuple((Box(low, high, (P_k,)), ...))))`` with finite bounds
            and whose observation space is a 1-D Box (``TypeError`` otherwise). The agents'
            [-1, 1] parameters are mapped to each Box's bounds; the Rust loop calls the env
            at every step. It must be picklable: checkpoints hold it, so a resume is exact.
        algo: one of :data:`ALGOS`.
        seed: the run seed (every random stream of the run derives from it).
        steps: the RL budget in env steps (default: the paper's for the env).
        out: the run directory (default ``runs/<env>/<algo>/seed<seed>``); a directory with a
            checkpoint of the same run resumes from it.
        profile: ``"paper"`` (the paper's hyperparameter table), ``"release"`` (the official
            release's bugs), or another built-in profile.
        set: ``"key=value"`` overrides, as ``hyar train --set`` takes them.
        log_secs: a progress line on stderr at most this often (0: none).
        eval_env: a Gymnasium env's evaluation instance (default: a deep copy of ``env``).
        name: a Gymnasium env's name in the run (default: its registered id, made plain).
        metric: a Gymnasium env's score: ``"success"`` (the fraction of evaluation episodes
            whose last ``info["success"]`` is true) or ``"return"`` (the mean return).
        threads: threads for the training updates (the batch's products and Adam split over
            them, with the same numbers for any count); the env is stepped on the calling
            thread.
    """
    custom = not isinstance(env, str)
    if custom:
        check_space(env)
        if eval_env is None:
            eval_env = copy.deepcopy(env)
        else:
            check_space(eval_env)
        name = env_name(env) if name is None else name
        if metric not in ("success", "return"):
            raise ValueError(f"metric={metric!r}: 'success' (info['success']) or 'return'")
    else:
        if eval_env is not None or name is not None:
            raise TypeError("eval_env= and name= apply to a Gymnasium env, not to a built-in env's id")
        name = _builtin_name(env)
        if name == "hard-move":
            raise ValueError("name Hard Move with its n: 'hard-move-4', 'hard-move-6', ...")
    overrides = _overrides(set, steps)
    if profile is not None:
        overrides.insert(0, f"profile={profile}")
    if out is None:
        out = Path("runs") / name / algo / f"seed{seed}"
    if int(seed) < 0:
        raise ValueError(f"seed={seed} must be non-negative")
    _check_threads(threads)
    if custom:
        final = _hyar.train_python(
            Adapter(env),
            Adapter(eval_env),
            name,
            "success rate" if metric == "success" else "mean return",
            algo,
            int(seed),
            os.fspath(out),
            overrides,
            float(log_secs),
            int(threads),
        )
    else:
        final = _hyar.train_builtin(name, algo, int(seed), os.fspath(out), overrides, float(log_secs), int(threads))
    return json.loads(final)


def fork(
    source: Union[str, os.PathLike],
    out: Union[str, os.PathLike],
    *,
    steps: Optional[int] = None,
    set: Iterable[str] = (),
    at: Optional[int] = None,
    log_secs: float = 60.0,
    threads: int = 1,
) -> tuple:
    """Continue the run in ``source`` (a built-in env's run directory with a checkpoint,
    finished or not) in the new directory ``out``, and return ``(final, fork)``: the fork's
    final.json and fork.json as dicts.

    ``at`` forks the checkpoint ``source`` kept at that step instead of its last one: a run
    trained with ``set=["train.keep_checkpoint_every=N"]`` keeps one at step 0 (after warm-up
    and pre-training) and at every multiple of ``N``; a step it did not keep raises
    ``ValueError`` naming those it did.

    The fork starts from the checkpoint's whole state (networks, optimizers, buffers, envs,
    random streams) with the source's logs up to it; ``source`` is not changed. Only what
    that state does not fix may differ: ``steps`` (the budget, counted from the source's
    start; a finished run needs a larger one), ``train.eval_every``, ``train.eval_episodes``,
    ``train.final_evals`` and HyAR's ``hyar.sigma_start``, ``hyar.sigma_end``,
    ``hyar.sigma_decay_episodes``, its learner's rates and actor update rule
    (``td3.actor_lr``, ``td3.critic_lr``, ``td3.tau``, ``td3.tau_actor``,
    ``td3.actor_update``; HyAR-DDPG's ``ddpg.actor_lr``, ``ddpg.critic_lr``,
    ``ddpg.tau_actor``, ``ddpg.tau_critic``, ``ddpg.actor_update``) and its representation's ``repr.lr``,
    ``repr.update_every_episodes`` (0 freezes it) and ``repr.lsc_range_pct`` in ``set``
    (``hyar.FORKABLE`` lists them). Any other key raises ``ValueError`` naming it, before
    anything is written. Called again, it resumes an interrupted fork (with the same
    arguments only).
    """
    overrides = _overrides(set, steps)
    _check_threads(threads)
    if at is not None:
        at = _step(at)
    final, record = _hyar.fork_builtin(
        os.fspath(source), os.fspath(out), overrides, float(log_secs), int(threads), at
    )
    return json.loads(final), json.loads(record)


class Policy:
    """A trained run's greedy policy (see :func:`load`)."""

    def __init__(self, inner, adapter: Optional[Adapter]):
        self._inner = inner
        self._adapter = adapter
        #: The run's env, algorithm and RL steps.
        self.env, self.algo, self.total_steps = inner.env, inner.algo, inner.total_steps

    def act(self, obs) -> tuple:
        """The greedy action for ``obs``: ``(k, params)``, ``params`` a tuple of one array per
        discrete action as the env's ``step`` takes it (in [-1, 1] on the built-in envs, in
        the Box bounds of the env given to :func:`load`)."""
        k, x = self._inner.act(np.asarray(obs, dtype=np.float64).reshape(-1).tolist())
        if self._adapter is not None:
            return self._adapter.to_env(k, x)
        params = tuple(np.zeros(p) for p in self._inner.param_sizes)
        params[k][:] = x
        return k, params

    def latent(self, obs) -> dict:
        """A HyAR run's latent action for ``obs`` under the greedy policy, as the paper's t-SNE
        (App. C) reads it: ``{"k": int, "e": array, "z": array, "delta_hat": array}``, the
        discrete action the actor's ``e`` decodes to, the actor's discrete and continuous latents
        (in [-1, 1]) and the representation's predicted state change s' - s for that action.
        A ValueError for a run without latent actions (any algorithm but hyar-td3 / hyar-ddpg)."""
        k, e, z, d = self._inner.latent(np.asarray(obs, dtype=np.float64).reshape(-1).tolist())
        f = lambda v: np.asarray(v, dtype=np.float32)
        return {"k": k, "e": f(e), "z": f(z), "delta_hat": f(d)}


def load(run_dir: Union[str, os.PathLike], env: Optional["gym.Env"] = None) -> Policy:
    """The policy of the run in ``run_dir`` (its last checkpoint). For a run on a Gymnasium
    env, pass that ``env`` (or one like it) so actions come in its Box bounds; its class must
    be importable, since the checkpoint holds the env pickled."""
    adapter = None
    if env is not None:
        check_space(env)
        adapter = Adapter(env)
    return Policy(_hyar.load_policy(os.fspath(run_dir)), adapter)
