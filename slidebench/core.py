"""The loop's data types, the layer every other one builds on: what an observation looks like
(`ObsLayout`), what a method knows of its env (`EnvInfo`), and what the loop hands it (`Transition`,
`Episode`, `EpisodeContext`). Envs, learners, methods and recording depend on this module; it
depends only on the task-parameter spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from slidebench.envs.spec import Params, TaskSpace

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True)
class ObsLayout:
    """Shapes of one observation: gripper features, object slots x features, presence mask."""

    gripper_dim: int
    n_slots: int
    object_dim: int

    @property
    def flat_dim(self) -> int:
        return self.gripper_dim + self.n_slots * (self.object_dim + 1)

    @classmethod
    def from_observation(cls, obs: Mapping[str, np.ndarray]) -> ObsLayout:
        n_slots, object_dim = np.shape(obs["objects"])
        return cls(int(np.shape(obs["gripper"])[0]), int(n_slots), int(object_dim))

    def flatten(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One float32 vector [gripper, objects (row-major), mask]: the replay/storage format."""
        return np.concatenate([
            np.asarray(obs["gripper"], np.float32).ravel(),
            np.asarray(obs["objects"], np.float32).ravel(),
            np.asarray(obs["object_mask"], np.float32).ravel(),
        ])

    def split(self, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Inverse of `flatten` on a batch [..., flat_dim] -> gripper, objects [.., N, F], mask."""
        g = self.gripper_dim
        o = self.n_slots * self.object_dim
        gripper = flat[..., :g]
        objects = flat[..., g:g + o].reshape(*flat.shape[:-1], self.n_slots, self.object_dim)
        mask = flat[..., g + o:]
        return gripper, objects, mask



Phase = Literal["pretrain", "target"]
ParamsChoice = Mapping[str, Any] | Callable[[np.random.Generator], Mapping[str, Any]] | None


@dataclass(frozen=True)
class EnvInfo:
    """What a method may know about the task family before it acts."""

    family: str
    layout: ObsLayout
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    space: TaskSpace
    horizon: int
    target_iters: int = 0
    """Iterations of this run's target stage, for schedules set as a fraction of it (epsilon)."""
    return_bound: float = math.inf
    """The largest return any policy can collect in the target task (`TabletopTask.return_bound`):
    a value estimate above it has diverged."""

    @property
    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the env's actions: `act` returns actions within them."""
        return self.action_low, self.action_high


@dataclass(frozen=True)
class Transition:
    """One environment step, observations flattened with `EnvInfo.layout`."""

    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool      # discount 0 (table collision); a 20-step truncation is not terminal
    truncated: bool = False   # the episode's time limit ended it here


@dataclass(frozen=True)
class Episode:
    """A finished episode: obs [T+1, D], actions [T, A], rewards [T], and its task parameters."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    params: Params
    terminated: bool


@dataclass(frozen=True)
class EpisodeContext:
    """Where an episode sits in a run, for observers such as the trajectory recorder."""

    phase: Phase
    iteration: int        # iterations of this phase done before the episode
    evaluation: bool      # a greedy evaluation episode (not used for learning)
    index: int            # episode number within its phase (training) or evaluation round
