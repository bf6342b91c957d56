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

from slidebench.dqn import DQNConfig
from slidebench.hierarchy import StageConfig
from slidebench.methods import register
from slidebench.methods._skills import SkillMethod, build_sections
from slidebench.methods.protocol import EnvInfo
from slidebench.sac import SACConfig


@dataclass
class HrlConfig:
    """HRL's own settings; the learners' settings are their own config sections."""

    n_skills: int = 64
    """K, the size of pi_h's action space (paper: the same architecture as SLIDE's components,
    whose K is 64, "Implementation Details")."""


@register("hrl")
class Hrl(SkillMethod):
    """HRL as a method adapter (see the module docstring)."""

    pretrains = False
    name = "hrl"

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        own, sections = build_sections(cfg, HrlConfig, {
            "sac": SACConfig, "dqn": DQNConfig, "stage": StageConfig}, device)
        if not sections["stage"].finetune_skills:
            raise ValueError("method.stage.finetune_skills: hrl trains its skills only in the "
                             "target stage; false would leave them random")
        self.cfg = own
        super().__init__(info, own.n_skills, sections["sac"], sections["dqn"], sections["stage"],
                         seed)
