"""PushEnv: push objects of each category into that category's goal region.

Paper ("Experiment Setup"): 15 task parameters (object category and size per object; goal size and
2-D goal location per category); the fingers are fixed, so objects can only be pushed; the robot
observes the gripper and the objects but not the goals; the reward is each object's displacement
towards its goal, positive or negative.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_control import mjcf

from slidebench.envs import contacts
from slidebench.envs import objects as objs
from slidebench.envs.spec import Params, TaskSpace
from slidebench.envs.tabletop import (
    DEFAULT_MOTION,
    HIDDEN,
    N_SLOTS,
    WORKSPACE_FLOOR_Z,
    Motion,
    ParamsSource,
    TabletopTask,
    Workspace,
    object_state,
)

REWARD_SCALE = 5.0   # reward per metre of progress; our choice: an object ~0.3 m away is worth ~1.5


GOAL_MARGIN = 0.04   # objects start at least this far outside a present category's goal disc, m
TRAVEL_Z = 0.14      # oracle: travel height, above the tallest can (0.07 m)
CLOSE = 0.015        # oracle: a waypoint counts as reached within this distance
PUSH_Z = 0.012       # oracle: fingertip height while pushing
STANDOFF = 0.02     # oracle: fingertip centre behind the object's footprint circle when lining up
PUSH_STEP = 0.08     # oracle: travel per pushing step (our choice: 0.15 m steps knocked boxes over)
HAND_CLEARANCE = 0.025  # oracle: the line-up point keeps this far outside other objects' footprints


def push_height(category: str, size: float) -> float:
    """Oracle fingertip height while pushing an object."""
    return PUSH_Z


def goal_distance(xy: np.ndarray, goal: np.ndarray, goal_size: float) -> float:
    """Distance from an object to the edge of its goal disc (0 inside)."""
    return max(0.0, float(np.linalg.norm(xy - goal)) - goal_size)


class PushTask(TabletopTask):
    """PushEnv as a composer task: 3-D end-effector targets, fingers closed."""

    family = "PushEnv"
    actuated_fingers = False
    # The top is the oracle's travel height plus 1 cm (our choice; 0.25 before): the paper's
    # "constrained 3D space above the table" needs no more than lifting over the tallest object,
    # and every centimetre above it is air. Measured on PushEnv-A with uniform random actions
    # (200 episodes): 40 % of episodes move an object with a 0.15 m top, 12.5 % with 0.25 m.
    workspace = Workspace(low=(-0.3, -0.3, WORKSPACE_FLOOR_Z), high=(0.3, 0.3, TRAVEL_Z + 0.01))
    home = (0.0, 0.0, TRAVEL_Z + 0.01)
    fingertip_friction_solref = contacts.FINGERTIP_FRICTION_SOLREF

    def __init__(self, space: TaskSpace, params: ParamsSource, seed: int | None,
                 motion: Motion = DEFAULT_MOTION) -> None:
        super().__init__(space, params, seed, motion)
        self._previous = np.zeros(N_SLOTS)

    def goals(self, params: Params | None = None) -> dict[str, tuple[np.ndarray, float]]:
        """Goal centre (x, y) and radius per category."""
        p = self.params if params is None else params
        return {c: (np.array([p[f"{c}_goal_x"], p[f"{c}_goal_y"]]), float(p[f"{c}_goal_size"]))
                for c in objs.CATEGORIES}

    def _avoid_regions(self, params: Params) -> list[tuple[np.ndarray, float]]:
        # No object starts inside (or within 4 cm of) the goal disc of a category present in the
        # episode, so each one has something to push; an absent category's goal is no obstacle.
        present = self.present_categories(params)
        return [(centre, radius + GOAL_MARGIN) for c, (centre, radius) in self.goals(params).items()
                if c in present]

    def _apply_family_params(self, physics: mjcf.Physics, params: Params) -> None:
        m, d = physics.model.ptr, physics.data.ptr
        present = self.present_categories(params)
        for category, (centre, radius) in self.goals(params).items():
            where = np.array([*centre, 0.001]) if category in present else HIDDEN
            self.set_marker(d, m, category, where, radius)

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

    def make_oracle(self) -> PushOracle:
        return PushOracle(self)

    def return_bound(self) -> float:
        """The largest return, discounted or not, any policy can collect in this task instance:
        the reward telescopes to REWARD_SCALE x (initial - final distances), so it is at most
        REWARD_SCALE x each present object's largest distance from its goal over the workspace
        (discounting only shrinks a sum of potential differences whose potential is <= 0)."""
        low, high = np.asarray(self.workspace.low[:2]), np.asarray(self.workspace.high[:2])
        corners = np.array([[x, y] for x in (low[0], high[0]) for y in (low[1], high[1])])
        goals = self.goals()
        total = 0.0
        for i in range(N_SLOTS):
            category = self.params[f"object{i}_category"]
            if category != "none":
                centre, radius = goals[category]
                total += max(0.0, float(np.linalg.norm(corners - centre, axis=1).max()) - radius)
        return REWARD_SCALE * total


class PushOracle:
    """Push each object that is outside its goal: line up behind it, slide it in, lift away."""

    def __init__(self, task: PushTask) -> None:
        self.task = task
        self._active: int | None = None
        self._phase = "travel"

    def _pending(self, obs: dict) -> list[int]:
        goals = self.task.goals()
        out = []
        for i in range(N_SLOTS):
            category, _, pos = object_state(self.task, obs, i)
            if category == "none":
                continue
            centre, radius = goals[category]
            if np.linalg.norm(pos[:2] - centre) > 0.5 * radius:
                out.append(i)
        return out

    def _line_up(self, obs: dict, i: int) -> tuple[np.ndarray, float, np.ndarray]:
        """Direction to object i's goal, the push's standoff and the point to line up at."""
        category, size, pos = object_state(self.task, obs, i)
        to_goal = self.task.goals()[category][0] - pos[:2]
        u = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        reach = objs.CATEGORY_SPECS[category].footprint_radius(size) + STANDOFF
        return u, reach, pos[:2] - u * reach

    def _line_up_is_clear(self, obs: dict, i: int) -> bool:
        """Whether the hand can come down at object i's line-up point without landing on another
        object (a hand lowered onto a dish's rim flips it at over 1 m/s)."""
        behind = self._line_up(obs, i)[2]
        for j in range(N_SLOTS):
            category, size, pos = object_state(self.task, obs, j)
            if j == i or category == "none":
                continue
            radius = objs.CATEGORY_SPECS[category].footprint_radius(size)
            if np.linalg.norm(pos[:2] - behind) < radius + HAND_CLEARANCE:
                return False
        return True

    def __call__(self, timestep: dm_env.TimeStep) -> np.ndarray:
        if timestep.first():
            self._active, self._phase = None, "travel"
        obs = timestep.observation
        tip = np.asarray(obs["gripper"][:3])
        pending = self._pending(obs)
        clear = [j for j in pending if self._line_up_is_clear(obs, j)]
        if self._active not in pending or (self._phase == "travel" and self._active not in clear
                                           and clear):
            self._active = min(clear or pending, key=lambda j: np.linalg.norm(
                obs["objects"][j, :2] - tip[:2])) if pending else None
            self._phase = "travel"
        if self._active is None:
            return self.task.workspace.to_action(np.array([tip[0], tip[1], TRAVEL_Z]))
        category, size, pos = object_state(self.task, obs, self._active)
        u, reach, behind = self._line_up(obs, self._active)
        centre, _ = self.task.goals()[category]
        to_goal = centre - pos[:2]
        push_z = push_height(category, size)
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
            np.array([*(tip[:2] + u * min(distance, PUSH_STEP)), push_z]))
