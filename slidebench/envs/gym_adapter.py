"""Gymnasium view of the dm_env environments, registered as `slidebench/<Name>-v0`.

Registering reads the task-parameter spec only; MuJoCo and dm_control load when an env is made.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from slidebench.envs.spec import env_names


def _box(spec: Any) -> spaces.Box:
    low = getattr(spec, "minimum", -np.inf)
    high = getattr(spec, "maximum", np.inf)
    return spaces.Box(np.broadcast_to(low, spec.shape).astype(np.float64),
                      np.broadcast_to(high, spec.shape).astype(np.float64),
                      shape=spec.shape, dtype=np.float64)


class GymEnv(gymnasium.Env):
    """A slidebench environment through the Gymnasium API.

    `terminated` is a table collision (dm_env discount 0); `truncated` is the 20-step limit.
    `info["params"]` holds the episode's task parameters.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"]}

    def __init__(self, name: str, render_mode: str | None = None, **kwargs: Any) -> None:
        from slidebench.envs.registry import make_env  # MuJoCo: only once an env is made

        self._env = make_env(name, **kwargs)
        self.metadata = {**GymEnv.metadata, "render_fps": 1.0 / self._env.control_timestep()}
        self.render_mode = render_mode
        self.observation_space = spaces.Dict(
            {k: _box(s) for k, s in self._env.observation_spec().items()})
        self.action_space = _box(self._env.action_spec()).__class__(
            self._env.action_spec().minimum.astype(np.float32),
            self._env.action_spec().maximum.astype(np.float32), dtype=np.float32)

    @property
    def dm_env(self) -> Any:
        return self._env

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._env.task.reseed(seed)
        timestep = self._env.reset()
        return dict(timestep.observation), {"params": dict(self._env.task.params)}

    def step(self, action: np.ndarray
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        timestep = self._env.step(np.asarray(action, dtype=np.float64))
        terminated = timestep.last() and timestep.discount == 0.0
        truncated = timestep.last() and not terminated
        return (dict(timestep.observation), float(timestep.reward), bool(terminated),
                bool(truncated), {"params": dict(self._env.task.params)})

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        self._env.task.pose_arm(self._env.physics)
        return self._env.physics.render(height=256, width=256, camera_id="overview")


def register_all() -> None:
    """Register every family and target with Gymnasium (idempotent)."""
    for name in env_names():
        env_id = f"slidebench/{name}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="slidebench.envs.gym_adapter:GymEnv",
                               kwargs={"name": name}, max_episode_steps=None)
