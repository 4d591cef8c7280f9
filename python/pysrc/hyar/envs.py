"""The paper's benchmarks as Gymnasium envs, stepped by the Rust simulators.

Each env takes an action ``(k, params)``: ``k`` the discrete action, ``params`` a tuple with one
array per discrete action (only ``params[k]`` is read), every value in [-1, 1], the units the
agents act in (the env maps them to its raw units exactly as the reference wrappers do).
:class:`RawUnits` wraps an env to take raw units instead: Platform's run / hop / leap
distances, Goal's kick-to x and shot heights, Catch Point's heading in radians, Hard Move's
force scale.
"""

from __future__ import annotations

import json
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _hyar

__all__ = ["HyarEnv", "RawUnits", "ENV_IDS"]

#: Gymnasium ids and the built-in env each makes (``HardMove-v0`` takes ``n=``).
ENV_IDS = {
    "hyar/Platform-v0": "platform",
    "hyar/Goal-v0": "goal",
    "hyar/HardGoal-v0": "hard-goal",
    "hyar/CatchPoint-v0": "catch-point",
    "hyar/HardMove-v0": "hard-move",
}

_OPTION_KEYS = ("init",)


class HyarEnv(gym.Env):
    """One of the paper's parameterized-action benchmarks.

    Args:
        name: the env as ``hyar train --env`` names it (``"platform"``, ``"hard-move-6"``, ...).
        n: Hard Move's actuator count, when ``name`` is ``"hard-move"``.
        noise_free: normal draws return their mean, uniform draws their midpoint.
        max_steps: the step cap (0 keeps the official code's: Platform 200, Catch Point 25,
            Hard Move 30; Goal's episode end is built in).
        paper_ten_segments: Hard Goal's ten equal goal segments (the paper's text) instead of
            the code's.
        catch_chances: Catch Point's failed catches allowed (code 11, paper 10).

    ``reset(seed=s)`` starts the same noise stream as the Rust env made with seed ``s`` (so
    the same actions give the same trajectory as ``hyar env replay --seed s``);
    ``reset(options={"init": {...}})`` starts the episode from an explicit initial state, the
    JSON object ``hyar env replay --init`` takes (``{"y0": ...}`` on Goal, ``{"agent": [x, y],
    "target": [x, y]}`` on Catch Point and Hard Move). ``info`` holds ``success`` (the paper's
    success flag) and ``substeps`` (simulator steps the action took).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        name: str = "platform",
        *,
        n: Optional[int] = None,
        noise_free: bool = False,
        max_steps: int = 0,
        paper_ten_segments: bool = False,
        catch_chances: int = 11,
    ):
        if name == "hard-move":
            if n is None:
                raise ValueError("hard-move takes n=, the actuator count (4, 6, 8 or 10 in the paper)")
            name = f"hard-move-{int(n)}"
        elif n is not None:
            raise ValueError(f"n= applies to hard-move, not {name}")
        self._options = json.dumps(
            {
                "noise_free": bool(noise_free),
                "max_steps": int(max_steps),
                "paper_ten_segments": bool(paper_ten_segments),
                "catch_chances": int(catch_chances),
            }
        )
        self._raw = _hyar.RawEnv(name, 0, self._options)
        self.name = self._raw.name
        self.metric = self._raw.metric
        sizes = self._raw.param_sizes
        self.action_space = spaces.Tuple(
            (
                spaces.Discrete(len(sizes)),
                spaces.Tuple(tuple(spaces.Box(-1.0, 1.0, (p,), dtype=np.float64) for p in sizes)),
            )
        )
        # Scaled to about [-1, 1], but not clipped (as the reference wrappers scale them).
        self.observation_space = spaces.Box(-np.inf, np.inf, (self._raw.obs_dim,), dtype=np.float64)
        self._seeded = False
        self._fixed_init = False

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(_OPTION_KEYS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; {self.name} takes {list(_OPTION_KEYS)}")
        init = options.get("init")
        if seed is not None or init is not None or not self._seeded or self._fixed_init:
            stream = int(seed) if seed is not None else int(self.np_random.integers(0, 2**63))
            if stream < 0:
                raise ValueError(f"seed {seed} must be non-negative")
            self._raw.reseed(stream, None if init is None else json.dumps(init))
            self._seeded = True
            self._fixed_init = init is not None
            obs = self._raw.obs()
        else:
            obs = self._raw.reset()
        init = {key: v for key, v in json.loads(self._raw.initial_state()).items() if v is not None}
        return np.asarray(obs, dtype=np.float64), {"initial_state": init}

    def step(self, action: Any):
        k, params = _split(action, self.action_space, self.name)
        if self._raw.episode_over:
            raise RuntimeError(f"{self.name}: the episode is over; call reset before stepping again")
        obs, reward, terminated, truncated, success, substeps = self._raw.step(k, params)
        return (
            np.asarray(obs, dtype=np.float64),
            float(reward),
            bool(terminated),
            bool(truncated),
            {"success": bool(success), "substeps": int(substeps)},
        )


def _split(action: Any, space: spaces.Tuple, name: str) -> tuple[int, list]:
    """``(k, params)`` -> ``(k, params[k] as a list of floats)``; a malformed action raises
    ``ValueError`` naming what was expected."""
    expected = f"{name}: an action is (k, params), k an int, params a tuple of one array per discrete action"
    try:
        k, params = action
    except (TypeError, ValueError):
        raise ValueError(f"{expected}; got {action!r}") from None
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
        raise ValueError(f"{expected}; k is {k!r}")
    k = int(k)
    K = space[0].n
    if k < 0:
        raise ValueError(f"{name}: discrete action {k} out of range (K = {K})")
    if k >= K:
        # The Rust env refuses it, naming itself.
        return k, []
    try:
        x = np.asarray(params[k], dtype=np.float64).reshape(-1)
    except (TypeError, IndexError, ValueError):
        raise ValueError(f"{expected}; params[{k}] is missing or not numbers") from None
    return k, x.tolist()


class RawUnits(gym.ActionWrapper):
    """A :class:`HyarEnv` taking each parameter in its raw units.

    Every env maps the agents' x in [-1, 1] affinely to a raw value (``param_ranges`` gives
    its value at x = -1 and x = +1); this wrapper's Boxes span those raw values and it maps
    back. Hard Goal's shot segments run the official code's way (x = +1 at a segment's left
    end), and the code's degenerate third segment takes its one value; Goal's kick-to keeps
    its unused second parameter in [-1, 1]. A raw value outside its Box raises
    ``ValueError`` naming it.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, HyarEnv):
            raise TypeError(f"RawUnits wraps a hyar env; got {type(base).__name__}")
        self._ranges = [[(float(a), float(b)) for a, b in r] for r in base._raw.param_ranges]
        boxes = []
        for r in self._ranges:
            lo = np.array([min(a, b) for a, b in r], dtype=np.float64)
            hi = np.array([max(a, b) for a, b in r], dtype=np.float64)
            boxes.append(spaces.Box(lo, hi, (len(r),), dtype=np.float64))
        self.action_space = spaces.Tuple((spaces.Discrete(len(boxes)), spaces.Tuple(tuple(boxes))))
        self._name = base.name

    def action(self, action: Any):
        k, raw = _split(action, self.action_space, self._name)
        if k >= len(self._ranges):
            return k, ()
        r = self._ranges[k]
        if len(raw) != len(r):
            raise ValueError(f"{self._name}: action {k} takes {len(r)} parameter(s), got {len(raw)}")
        x = []
        for i, (v, (a, b)) in enumerate(zip(raw, r)):
            lo, hi = min(a, b), max(a, b)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{self._name}: raw parameter {i} of action {k} is {v}; it must be in [{lo}, {hi}]")
            x.append(0.0 if a == b else min(1.0, max(-1.0, 2.0 * (v - a) / (b - a) - 1.0)))
        params = [np.zeros(len(rr)) for rr in self._ranges]
        params[k] = np.asarray(x)
        return k, tuple(params)
