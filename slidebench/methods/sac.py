"""SAC baseline (paper, "Baselines"): flat SAC trained directly on the target task.

"It uses similar actor network and critic network as in our method except that the outputs are not
conditioned on the skill index": the shared `SACLearner` with K = 0, fed by the shared
`OffPolicyTrainer` on the stage's schedule. No pre-training, no hierarchy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slidebench.core import EnvInfo, Episode, ParamsChoice, Phase, Transition
from slidebench.learners.sac import SACConfig, SACLearner
from slidebench.methods import register
from slidebench.methods._skills import refuse_skills
from slidebench.methods.offpolicy import OffPolicyTrainer
from slidebench.methods.schema import Contract, MethodConfig, configure


@dataclass(frozen=True)
class FlatSACConfig(MethodConfig):
    """The flat SAC baseline has no settings of its own, only its `sac` and `stage` sections
    (`stage.finetune_skills` must stay true)."""

    sac: SACConfig = field(default_factory=SACConfig)
    """The actor and critics, SLIDE's skill networks without the skill input (slidebench/learners/sac.py)."""


@register("sac")
class FlatSAC:
    """Flat SAC as a method adapter (see the module docstring)."""

    pretrains = False
    config = FlatSACConfig
    contract = Contract(metrics=("sac/",), spans_actions=True)

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        if not self.cfg.stage.finetune_skills:
            raise ValueError("method.stage.finetune_skills: sac has no pre-trained policy to "
                             "freeze; false would leave it untrained")
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(2)]
        self.agent = SACLearner(info.layout, info.act_dim, 0, self.cfg.sac, seeds[0],
                                info.action_bounds)
        self.rng = np.random.default_rng(seeds[1])
        self.trainer = OffPolicyTrainer.for_sac(self.agent, self.cfg.stage, self.rng, prefix="sac/")

    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        return None

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        if explore and self.trainer.acts_randomly:
            return self.agent.random_action(self.rng)
        return self.agent.act(obs, None, deterministic=not explore)

    def current_skill(self) -> int | None:
        return None

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        return self.trainer.observe(transition, None)

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {}

    def skills_state_dict(self) -> dict[str, Any]:
        return {}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        refuse_skills("sac", state)

    def state_dict(self) -> dict[str, Any]:
        return {"sac": self.agent.state_dict(), "trainer": self.trainer.state_dict(),
                "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.agent.load_state_dict(state["sac"])
        self.trainer.load_state_dict(state["trainer"])
        self.rng.bit_generator.state = state["rng"]
