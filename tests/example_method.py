"""The README's example method adapter, shared by the tests that need a method without learning."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from slidebench.core import EnvInfo, Episode, Phase, Transition


class ExampleRandom:
    """The README's example adapter: uniform random actions, no pre-training, no learning."""

    pretrains = False

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"):
        self.info, self.rng = info, np.random.default_rng(seed)

    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> None:
        return None

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        return self.rng.uniform(self.info.action_low, self.info.action_high)

    def current_skill(self) -> int | None:
        return None

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        return {}

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {"steps": float(len(episode.actions))}

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]

    def skills_state_dict(self) -> dict[str, Any]:
        return {}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        pass
