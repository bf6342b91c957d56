"""The method-adapter protocol: what the shared loop asks of a method, and nothing more.

A method never owns the environment loop. The loop (slidebench/loop.py) tells it when an episode
starts (and, in pre-training, lets it choose the episode's task parameters), asks it for actions,
hands it every transition and every finished episode, and checkpoints it through `state_dict`.
Learning happens inside `observe` / `end_episode`; metrics come back as values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from slidebench.envs.spec import Params, TaskSpace
from slidebench.nets import ObsLayout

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


@runtime_checkable
class Method(Protocol):
    """A skill-learning or RL method as the loop drives it.

    `pretrains`: whether the loop runs a pre-training stage (on the family, no target in sight).
    Two optional class attributes declare the method's config schema (`config`) and what the
    contract tests may expect of it (`contract`): see slidebench/methods/schema.py.
    """

    pretrains: bool

    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        """Start an episode; in pre-training return its task parameters (None: uniform)."""
        ...

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        """An action for a flat observation; `explore=False` during evaluation."""
        ...

    def current_skill(self) -> int | None:
        """The skill index behind the latest action (pre-training: z; target stage: pi_h's
        choice), or None for methods without skills; recorded with each step."""
        ...

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        """Learn from one step (store it, update networks); return metrics (may be empty)."""
        ...

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        """Learn from a finished training episode; return metrics (may be empty)."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-exactly: networks, optimisers, buffers, RNGs."""
        ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...

    def skills_state_dict(self) -> dict[str, Any]:
        """The reusable pre-training artifact (the learned skills); {} if none."""
        ...

    def load_skills(self, state: Mapping[str, Any]) -> None:
        """Start the target stage from a pre-training artifact."""
        ...
