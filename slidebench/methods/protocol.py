"""The method-adapter protocol: what the shared loop asks of a method, and nothing more.

A method never owns the environment loop. The loop (slidebench/loop.py) tells it when an episode
starts (and, in pre-training, lets it choose the episode's task parameters), asks it for actions,
hands it every transition and every finished episode, and checkpoints it through `state_dict`.
Learning happens inside `observe` / `end_episode`; metrics come back as values.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from slidebench.core import Episode, ParamsChoice, Phase, Transition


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
