"""A small Gymnasium env for the tests: a point on [0, 2] must get within 0.05 of a target by
stepping (k = 0, move by up to 0.1) or leaping (k = 1, up to 0.5); parameters in raw units
(Box(-0.1, 0.1) and Box(-0.5, 0.5)), so the agents' [-1, 1] must be mapped to them."""

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Reach(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self):
        self.action_space = spaces.Tuple(
            (
                spaces.Discrete(2),
                spaces.Tuple(
                    (
                        spaces.Box(-0.1, 0.1, (1,), dtype=np.float32),
                        spaces.Box(-0.5, 0.5, (1,), dtype=np.float32),
                    )
                ),
            )
        )
        self.observation_space = spaces.Box(0.0, 2.0, (2,), dtype=np.float32)
        self.pos = self.target = 0.0
        self.steps = 0

    def _obs(self):
        return np.array([self.pos, self.target], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.target = self.np_random.uniform(0.0, 2.0, 2)
        self.steps = 0
        return self._obs(), {}

    def step(self, action):
        k, params = action
        assert self.action_space.contains((k, params)), action
        before = abs(self.pos - self.target)
        self.pos = float(np.clip(self.pos + float(params[k][0]), 0.0, 2.0))
        self.steps += 1
        after = abs(self.pos - self.target)
        success = after < 0.05
        truncated = not success and self.steps >= 20
        return self._obs(), before - after + (1.0 if success else 0.0), success, truncated, {"success": success}
