"""HRL baseline (paper, "Baselines"): SLIDE's hierarchy with skills trained from scratch.

"Trains the same hierarchical policy described in Sec. Background except that the skill policy is
jointly trained from scratch in the target tasks": pi_h (double DQN over K skills, one choice per
step) on top of a K-skill SAC policy that starts untrained and is finetuned on the target reward.
No pre-training. Everything is the shared `SkillMethod` with `pretrains = False`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from slidebench.core import EnvInfo
from slidebench.methods import register
from slidebench.methods._skills import HierarchyConfig, SkillMethod
from slidebench.methods.schema import configure


@dataclass(frozen=True)
class HrlConfig(HierarchyConfig):
    """HRL's settings: K and the learner sections (`stage.finetune_skills` must stay true)."""

    n_skills: int = 64
    """K, the size of pi_h's action space (paper: the same architecture as SLIDE's components,
    whose K is 64, "Implementation Details")."""


@register("hrl")
class Hrl(SkillMethod):
    """HRL as a method adapter (see the module docstring)."""

    pretrains = False
    config = HrlConfig
    name = "hrl"

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        if not self.cfg.stage.finetune_skills:
            raise ValueError("method.stage.finetune_skills: hrl trains its skills only in the "
                             "target stage; false would leave them random")
        super().__init__(info, self.cfg.n_skills, self.cfg.sac, self.cfg.dqn, self.cfg.stage,
                         self.skill_seeds(seed))
