"""DIAYN baseline (Eysenbach et al., ICLR 2019, "Diversity is All You Need"), then SLIDE's target stage.

Pre-training: every episode draws z ~ p(z) = Uniform(K) and a task w ~ Uniform(W) (paper,
"Baselines": the skill-learning baselines train "in randomly initialized environments sampled from
the parameterized task space"); the skill policy pi_l(a|s,z) is trained by SAC on the intrinsic
reward alone,

    r_t = log q(z | s_{t+1}) - log p(z)        (DIAYN, eq. 3; -log p(z) = log K),

where the discriminator q(z|s) classifies the skill from a single state and is trained by
cross-entropy on (s_{t+1}, z) pairs. As in DIAYN's implementation, discriminator and SAC learn from
the same minibatch at every update and the reward comes from the discriminator before its step.
q is the shared object-centric encoder with an MLP head of the same widths as the SAC heads (paper:
the same architecture for corresponding components). The target stage is the shared hierarchy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from slidebench.core import EnvInfo, ObsLayout
from slidebench.learners.nets import NetworkConfig, ObjectCentricEncoder, mlp
from slidebench.methods import register
from slidebench.methods._skills import (
    HierarchyConfig,
    NetworkReward,
    SkillMethod,
    check_n_skills,
)
from slidebench.methods.offpolicy import Batch
from slidebench.methods.schema import configure


@dataclass(frozen=True)
class StateDiscriminatorConfig(NetworkConfig):
    """Hyperparameters of DIAYN's discriminator q(z|s); it trains on the SAC minibatch. Width and
    Adam settings are the SLIDE paper's (DIAYN used 300-unit layers, but the paper compares
    methods with the same component architectures; its learning rate is also DIAYN's)."""


@dataclass(frozen=True)
class DiaynConfig(HierarchyConfig):
    """DIAYN's settings: K, the discriminator, and the shared learner sections."""

    n_skills: int = 64
    """K (our choice, the paper's rule: SLIDE's 64 skills, "Implementation Details", so that pi_h
    has the same action space in every skill method; DIAYN's own paper used 50 on its MuJoCo
    tasks)."""
    discriminator: StateDiscriminatorConfig = field(default_factory=StateDiscriminatorConfig)
    """q(z|s), whose log-probability is the skills' reward (the yaml's node
    `diayn_discriminator`)."""


class StateDiscriminator(nn.Module):
    """Flat state [B, flat_dim] -> logits [B, K] of q(z|s): object-centric encoder + MLP."""

    def __init__(self, layout: ObsLayout, n_skills: int, hidden: int) -> None:
        super().__init__()
        self.encoder = ObjectCentricEncoder(layout, hidden)
        self.head = mlp(self.encoder.out_dim, hidden, n_skills)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(obs))


def diayn_reward(logits: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """log q(z|s') - log p(z) [B] for logits [B, K] of q(.|s') and skills z [B], p(z) = 1/K.

    It is log K when q is sure of z, 0 when q is uniform and negative when q attributes s' to
    other skills.
    """
    n_skills = logits.shape[-1]
    log_q = logits.log_softmax(-1).gather(-1, z.long().unsqueeze(-1)).squeeze(-1)
    return log_q + math.log(n_skills)


class DiaynReward(NetworkReward):
    """q(z|s) and its Adam optimiser as an `IntrinsicReward`: score a batch, then a CE step."""

    def __init__(self, layout: ObsLayout, n_skills: int, cfg: StateDiscriminatorConfig,
                 seed: int) -> None:
        self.cfg = cfg
        super().__init__(lambda: StateDiscriminator(layout, n_skills, cfg.hidden), cfg, seed)

    def logits(self, next_obs: torch.Tensor) -> torch.Tensor:
        """q(.|s') logits [B, K] with the current weights, without gradients."""
        with torch.no_grad():
            return self.net(torch.as_tensor(next_obs, device=self.device).float())

    def relabel(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        """The batch's DIAYN rewards from q before its step, then one cross-entropy step on it."""
        next_obs = batch["next_obs"].to(self.device)
        z = batch["skill"].to(self.device).long()
        with torch.enable_grad():
            logits = self.net(next_obs)
            loss = F.cross_entropy(logits, z)
            self.minimise(loss)
        reward = diayn_reward(logits.detach(), z)
        accuracy = (logits.detach().argmax(-1) == z).float().mean()
        return reward, {"diayn/loss": loss.item(), "diayn/accuracy": accuracy.item(),
                        "diayn/reward": reward.mean().item()}


@register("diayn", learner_configs={"diayn_discriminator": StateDiscriminatorConfig})
class Diayn(SkillMethod):
    """DIAYN as a method adapter (see the module docstring)."""

    pretrains = True
    config = DiaynConfig
    name = "diayn"

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        objective = DiaynReward(info.layout, check_n_skills(self.cfg.n_skills),
                                self.cfg.discriminator, self.objective_seed(seed))
        super().__init__(info, self.cfg.n_skills, self.cfg.sac, self.cfg.dqn, self.cfg.stage,
                         self.skill_seeds(seed), objective)
