"""A user's Gymnasium env as the Rust training loop sees it.

The env's action space must be ``Tuple((Discrete(K), Tuple((Box(low_0, high_0, (P_0,)), ...))))``,
one Box per discrete action, with finite bounds (gym-platform's layout). The agents act in
[-1, 1]; :class:`Adapter` maps their parameters to each Box's bounds (``low + (x + 1) (high -
low) / 2``, as the reference wrappers do), fills the other actions' parameters with their Box's
midpoint, and reads ``info["success"]`` (False when absent).
"""

from __future__ import annotations

import pickle
import re
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

EXPECTED = "Tuple((Discrete(K), Tuple((Box(low, high, (P_k,)), ...)))) with one finite Box per discrete action"


def check_space(env: Any) -> None:
    """Raises ``TypeError`` naming what is expected if ``env`` cannot be trained on."""
    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium.Env or a built-in env's id; got {type(env).__name__}")
    a = env.action_space
    ok = (
        isinstance(a, spaces.Tuple)
        and len(a.spaces) == 2
        and isinstance(a.spaces[0], spaces.Discrete)
        and isinstance(a.spaces[1], spaces.Tuple)
        and len(a.spaces[1].spaces) == a.spaces[0].n
        and all(isinstance(b, spaces.Box) and len(b.shape) == 1 for b in a.spaces[1].spaces)
    )
    if not ok:
        raise TypeError(f"the env's action space must be {EXPECTED}; got {a}")
    for k, box in enumerate(a.spaces[1].spaces):
        if not (np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))):
            raise TypeError(f"action {k}'s Box has infinite bounds ({box}); the agents' [-1, 1] needs finite ones")
    o = env.observation_space
    if not (isinstance(o, spaces.Box) and len(o.shape) == 1):
        raise TypeError(f"the env's observation space must be a 1-D Box; got {o}")
    try:
        pickle.dumps(env)
    except Exception as e:  # noqa: BLE001 - any failure means the same thing here
        raise TypeError(
            f"the env must be picklable (a checkpoint holds its state so a run resumes exactly): {e}"
        ) from None


def env_name(env: Any) -> str:
    """A run's name for the env: its registered id, else its class name, made plain."""
    spec = getattr(env, "spec", None)
    raw = spec.id if spec is not None else type(env.unwrapped).__name__
    name = re.sub(r"[^a-z0-9_-]+", "-", raw.lower()).strip("-")[:64]
    if not name:
        name = "custom"
    # A user's env never takes a built-in env's name.
    if name in ("platform", "goal", "hard-goal", "hard_goal", "catch-point", "catch_point") or name.replace(
        "_", "-"
    ).startswith("hard-move-"):
        name = f"custom-{name}"[:64]
    return name


class Adapter:
    """The calls the Rust loop makes on a user's env (picklable with it)."""

    def __init__(self, env: gym.Env):
        self.env = env
        boxes = env.action_space.spaces[1].spaces
        self.low = [np.asarray(b.low, dtype=np.float64) for b in boxes]
        self.high = [np.asarray(b.high, dtype=np.float64) for b in boxes]
        self.dtypes = [b.dtype for b in boxes]
        self.param_sizes = [int(b.shape[0]) for b in boxes]
        self.obs_dim = int(env.observation_space.shape[0])
        self.mid = [((lo + hi) / 2).astype(dt) for lo, hi, dt in zip(self.low, self.high, self.dtypes)]

    def to_env(self, k: int, x: list) -> tuple:
        """The env's action for discrete action ``k`` with agent parameters ``x`` in [-1, 1]."""
        params = list(self.mid)
        raw = self.low[k] + (np.asarray(x, dtype=np.float64) + 1.0) * (self.high[k] - self.low[k]) / 2.0
        params[k] = np.clip(raw, self.low[k], self.high[k]).astype(self.dtypes[k])
        return (int(k), tuple(params))

    def _obs(self, obs: Any) -> list:
        v = np.asarray(obs, dtype=np.float64).reshape(-1)
        if v.shape[0] != self.obs_dim:
            raise ValueError(f"the env returned an observation of {v.shape[0]} values; its space has {self.obs_dim}")
        return v.tolist()

    def reset(self, seed: Any) -> list:
        obs, _info = self.env.reset(seed=seed)
        return self._obs(obs)

    def step(self, k: int, x: list) -> tuple:
        obs, reward, terminated, truncated, info = self.env.step(self.to_env(k, x))
        success = bool(info.get("success", False)) if isinstance(info, dict) else False
        return self._obs(obs), float(reward), bool(terminated), bool(truncated), success
