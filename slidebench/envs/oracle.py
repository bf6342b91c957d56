"""Scripted oracle policies that read the true task parameters.

They prove every target task is physically solvable with the action interface the learners get,
and their returns are the reference line of the figures. Both are closed-loop: at every step they
re-read the object positions and pick the next end-effector target from a few motion phases.
"""

from __future__ import annotations

from collections.abc import Callable

import dm_env
import numpy as np

from slidebench.envs import objects as objs
from slidebench.envs.tabletop import N_SLOTS, TabletopTask

Policy = Callable[[dm_env.TimeStep], np.ndarray]

TRAVEL_Z = 0.14      # above the tallest object (a can of size 0.035 is 0.084 m tall)
CLOSE = 0.015        # a waypoint counts as reached within this distance


def _object(task: TabletopTask, obs: dict, i: int) -> tuple[str, float, np.ndarray]:
    category = task.params[f"object{i}_category"]
    return category, float(task.params[f"object{i}_size"]), np.asarray(obs["objects"][i, :3])


class PushOracle:
    """Push each object that is outside its goal: line up behind it, slide it in, lift away."""

    def __init__(self, task: TabletopTask) -> None:
        self.task = task
        self._active: int | None = None
        self._phase = "travel"

    def _pending(self, obs: dict) -> list[int]:
        goals = self.task.goals()
        out = []
        for i in range(N_SLOTS):
            category, _, pos = _object(self.task, obs, i)
            if category == "none":
                continue
            centre, radius = goals[category]
            if np.linalg.norm(pos[:2] - centre) > 0.5 * radius:
                out.append(i)
        return out

    def __call__(self, timestep: dm_env.TimeStep) -> np.ndarray:
        if timestep.first():
            self._active, self._phase = None, "travel"
        obs = timestep.observation
        tip = np.asarray(obs["gripper"][:3])
        pending = self._pending(obs)
        if self._active not in pending:
            self._active = min(pending, key=lambda j: np.linalg.norm(
                obs["objects"][j, :2] - tip[:2])) if pending else None
            self._phase = "travel"
        if self._active is None:
            return self.task.workspace.to_action(np.array([tip[0], tip[1], TRAVEL_Z]))
        category, size, pos = _object(self.task, obs, self._active)
        centre, _ = self.task.goals()[category]
        to_goal = centre - pos[:2]
        u = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        reach = objs.CATEGORY_SPECS[category].footprint_radius(size) + 0.02
        behind = pos[:2] - u * reach
        push_z = 0.012
        offset = tip[:2] - behind
        lateral = abs(offset[0] * u[1] - offset[1] * u[0])
        along = float(np.dot(tip[:2] - pos[:2], u))
        lined_up = lateral < 0.012 and -reach - 0.03 < along < 0.0 and tip[2] < 0.04
        if self._phase == "push" and not lined_up:
            self._phase = "travel"
        if self._phase == "travel":
            if lined_up:
                self._phase = "push"
            elif tip[2] < 0.04 and along < 0.0 and np.linalg.norm(tip[:2] - behind) < 0.08:
                return self.task.workspace.to_action(np.array([*behind, push_z]))
            elif tip[2] < TRAVEL_Z - 0.03 and np.linalg.norm(tip[:2] - behind) > CLOSE:
                return self.task.workspace.to_action(np.array([tip[0], tip[1], TRAVEL_Z]))
            elif np.linalg.norm(tip[:2] - behind) > CLOSE:
                return self.task.workspace.to_action(np.array([*behind, TRAVEL_Z]))
            else:
                return self.task.workspace.to_action(np.array([*behind, push_z]))
        distance = float(np.linalg.norm(to_goal))
        return self.task.workspace.to_action(
            np.array([*(tip[:2] + u * min(distance, 0.15)), push_z]))


def oracle_for(task: TabletopTask) -> Policy:
    """The oracle of a task's family."""
    from slidebench.envs.tidy import TidyOracle

    oracles: dict[str, type] = {"PushEnv": PushOracle, "TidyEnv": TidyOracle}
    return oracles[task.family](task)
