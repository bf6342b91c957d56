"""PushEnv: push objects of each category into that category's goal region.

Paper ("Experiment Setup"): 15 task parameters (object category and size per object; goal size and
2-D goal location per category); the fingers are fixed, so objects can only be pushed; the robot
observes the gripper and the objects but not the goals; the reward is each object's displacement
towards its goal, positive or negative.
"""

from __future__ import annotations

import numpy as np
from dm_control import mjcf

from slidebench.envs import objects as objs
from slidebench.envs.spec import Params, TaskSpace
from slidebench.envs.tabletop import N_SLOTS, ParamsSource, TabletopTask, Workspace

REWARD_SCALE = 5.0   # reward per metre of progress; our choice: an object ~0.3 m away is worth ~1.5


def goal_distance(xy: np.ndarray, goal: np.ndarray, goal_size: float) -> float:
    """Distance from an object to the edge of its goal disc (0 inside)."""
    return max(0.0, float(np.linalg.norm(xy - goal)) - goal_size)


class PushTask(TabletopTask):
    """PushEnv as a composer task: 3-D end-effector targets, fingers closed."""

    family = "PushEnv"
    actuated_fingers = False
    workspace = Workspace(low=(-0.3, -0.3, -0.01), high=(0.3, 0.3, 0.25))

    def __init__(self, space: TaskSpace, params: ParamsSource, seed: int | None) -> None:
        super().__init__(space, params, seed)
        self._previous = np.zeros(N_SLOTS)

    def goals(self, params: Params | None = None) -> dict[str, tuple[np.ndarray, float]]:
        """Goal centre (x, y) and radius per category."""
        p = self.params if params is None else params
        return {c: (np.array([p[f"{c}_goal_x"], p[f"{c}_goal_y"]]), float(p[f"{c}_goal_size"]))
                for c in objs.CATEGORIES}

    def _avoid_regions(self, params: Params) -> list[tuple[np.ndarray, float]]:
        # An object must not start inside any goal disc of its family; keeping all goals clear is
        # simpler and keeps each episode's initial return potential positive.
        return [(centre, radius + 0.04) for centre, radius in self.goals(params).values()]

    def _apply_family_params(self, physics: mjcf.Physics, params: Params) -> None:
        m, d = physics.model.ptr, physics.data.ptr
        for category, (centre, radius) in self.goals(params).items():
            self.set_marker(d, m, category, np.array([*centre, 0.001]), radius)

    def _distances(self, physics: mjcf.Physics) -> np.ndarray:
        positions = self.object_positions(physics)
        goals = self.goals()
        out = np.zeros(N_SLOTS)
        for i in range(N_SLOTS):
            category = self.params[f"object{i}_category"]
            if category != "none":
                out[i] = goal_distance(positions[i, :2], *goals[category])
        return out

    def _on_episode_start(self, physics: mjcf.Physics) -> None:
        self._previous = self._distances(physics)

    def _before_motion(self, physics: mjcf.Physics) -> None:
        self._previous = self._distances(physics)

    def _reward(self, physics: mjcf.Physics) -> float:
        return REWARD_SCALE * float(np.sum(self._previous - self._distances(physics)))
