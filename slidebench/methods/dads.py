"""DADS baseline (Sharma et al., ICLR 2020, "Dynamics-Aware Unsupervised Discovery of Skills").

Pre-training: every episode draws z ~ p(z) = Uniform(K) and a task w ~ Uniform(W) (paper,
"Baselines"); a skill-dynamics model q(s'|s,z) is learnt by maximum likelihood and the skill policy
pi_l(a|s,z) is trained by SAC on the intrinsic reward alone (DADS, eq. 6):

    r(s, z, s') = log q(s'|s,z) - log( (1/L) sum_{i=1..L} q(s'|s,z_i) ),   z_i ~ p(z).

DADS samples L prior skills (L = 500 for its continuous skills); with K discrete, equally likely
skills we take all of them (L = K, z_i = i), which makes the second term the exact log-marginal
log p(s'|s) = log sum_i p(z_i) q(s'|s,z_i). r is positive exactly when z predicts s' better than
the skills do on average, and at most log K.

The model, as in DADS's released configs (`fix_variance=1`, `normalize_data=1`): a Gaussian over
the state change s' - s with fixed unit variance on standardised targets (running per-dimension
mean and variance; DADS uses batch normalisation's moving averages for the same purpose). Our
choices: one Gaussian instead of DADS's mixture of 4 experts; the gripper and object features are
predicted, with the features of absent object slots left out of the likelihood; the encoder is the
shared object-centric one with an MLP head of the SAC heads' widths (paper: the same architecture
for corresponding components); the model learns from the SAC minibatch of every update (off-policy
relabelling, our choice for the shared one-update-per-step loop; DADS alternates on-policy
collection with several model steps). Rewards come from the model before its step (Algorithm 1's
order in SLIDE). The target stage is the shared hierarchy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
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

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


@dataclass(frozen=True)
class SkillDynamicsConfig(NetworkConfig):
    """Hyperparameters of the skill-dynamics model q(s'|s,z); it trains on the SAC minibatch.
    Width and Adam settings are the SLIDE paper's (DADS used 512-unit layers, but the paper
    compares methods with the same component architectures; its lr is also DADS's
    `skill_dynamics_lr`)."""

    norm_momentum: float = 0.99
    """Decay of the running mean and variance that standardise s' - s (the moving-average
    momentum of TensorFlow's batch normalisation, which DADS's `normalize_data` uses)."""
    var_floor: float = 1e-6
    """Added to the running variance before standardising (our choice: std >= 1 mm per step for
    positions, so features that never move are not blown up into noise)."""


@dataclass(frozen=True)
class DadsConfig(HierarchyConfig):
    """DADS's settings: K, the skill-dynamics model, and the shared learner sections."""

    n_skills: int = 64
    """K discrete skills (our choice, the paper's rule: SLIDE's 64 skills, "Implementation
    Details", so that pi_h has the same action space in every skill method; DADS itself mostly
    learnt continuous skills)."""
    dynamics: SkillDynamicsConfig = field(default_factory=SkillDynamicsConfig)
    """q(s'|s,z), whose likelihood ratio is the skills' reward (the yaml's node `dads_dynamics`)."""


def delta_weights(layout: ObsLayout, obs: torch.Tensor) -> torch.Tensor:
    """Per predicted dimension, 1 if it counts in the likelihood: [B, gripper + slots * features].

    The gripper's features always count; an object slot's features count when the slot holds an
    object (its presence flag in `obs`).
    """
    _, _, mask = layout.split(obs)
    gripper = torch.ones(*obs.shape[:-1], layout.gripper_dim, dtype=obs.dtype, device=obs.device)
    objects = mask.unsqueeze(-1).expand(*mask.shape, layout.object_dim).flatten(-2)
    return torch.cat([gripper, objects], dim=-1)


def state_delta(layout: ObsLayout, obs: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """s' - s of the gripper and object features (the presence mask is constant in an episode)."""
    dim = layout.gripper_dim + layout.n_slots * layout.object_dim
    return (next_obs - obs)[..., :dim]


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """sum_d weight_d * log N(x_d; mean_d, 1) over the last dimension (unit variance, DADS's
    `fix_variance`); dimensions of weight 0 are left out."""
    return (weight * (-0.5 * (x - mean).square() - _HALF_LOG_2PI)).sum(-1)


def dads_reward(log_q: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """log q(s'|s,z) - log((1/L) sum_i q(s'|s,z_i)) [B] from log_q [B, L] = log q(s'|s,z_i) for
    every candidate skill z_i and the index z [B] of the skill that acted (DADS, eq. 6)."""
    n = log_q.shape[-1]
    own = log_q.gather(-1, z.long().unsqueeze(-1)).squeeze(-1)
    return own - torch.logsumexp(log_q, dim=-1) + math.log(n)


class SkillDynamics(nn.Module):
    """(s, z) -> mean of the standardised state change: object-centric encoder, then an MLP on
    the encoding concatenated with the skill's one-hot."""

    def __init__(self, layout: ObsLayout, n_skills: int, hidden: int) -> None:
        super().__init__()
        self.n_skills = n_skills
        self.encoder = ObjectCentricEncoder(layout, hidden)
        out_dim = layout.gripper_dim + layout.n_slots * layout.object_dim
        self.head = mlp(self.encoder.out_dim + n_skills, hidden, out_dim)

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Means [B, D] for the skills z [B]."""
        onehot = nn.functional.one_hot(z.long(), self.n_skills).to(obs.dtype)
        return self.head(torch.cat([self.encoder(obs), onehot], dim=-1))

    def all_skills(self, features: torch.Tensor) -> torch.Tensor:
        """Means [B, K, D] under every skill, from encodings [B, F] (`self.encoder(obs)`).

        The same function as `forward` for each z, computed without materialising B*K inputs: the
        first layer's product with a one-hot is a column of its weight, added to the shared part.
        """
        first = self.head[0]
        assert isinstance(first, nn.Linear)
        width = features.shape[-1]
        shared = features @ first.weight[:, :width].T + first.bias               # [B, H]
        hidden = shared.unsqueeze(-2) + first.weight[:, width:].T                # [B, K, H]
        return self.head[1:](hidden)


class RunningMoments:
    """Per-dimension running mean and variance of weighted samples (an exponential average).

    A dimension's first batch with any weight sets its moments; later batches move them by
    1 - momentum. Dimensions without weight in a batch keep theirs.
    """

    def __init__(self, dim: int, momentum: float, device: torch.device) -> None:
        self.momentum = momentum
        self.mean = torch.zeros(dim, device=device)
        self.var = torch.ones(dim, device=device)
        self.seen = torch.zeros(dim, dtype=torch.bool, device=device)

    def update(self, x: torch.Tensor, weight: torch.Tensor) -> None:
        """Fold in a batch x [B, D] with weights [B, D]."""
        total = weight.sum(0)
        has = total > 0
        denom = total.clamp(min=1.0)
        mean = (weight * x).sum(0) / denom
        var = (weight * (x - mean).square()).sum(0) / denom
        rate = torch.where(self.seen, torch.full_like(mean, 1.0 - self.momentum),
                           torch.ones_like(mean))
        rate = torch.where(has, rate, torch.zeros_like(rate))
        self.mean = self.mean + rate * (mean - self.mean)
        self.var = self.var + rate * (var - self.var)
        self.seen = self.seen | has

    def standardise(self, x: torch.Tensor, floor: float) -> torch.Tensor:
        return (x - self.mean) / (self.var + floor).sqrt()

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"mean": self.mean.clone(), "var": self.var.clone(), "seen": self.seen.clone()}

    def load_state_dict(self, state: Mapping[str, torch.Tensor]) -> None:
        self.mean, self.var = state["mean"].clone(), state["var"].clone()
        self.seen = state["seen"].clone()


class DadsReward(NetworkReward):
    """q(s'|s,z), its Adam optimiser and the target moments as an `IntrinsicReward`."""

    net: SkillDynamics

    def __init__(self, layout: ObsLayout, n_skills: int, cfg: SkillDynamicsConfig,
                 seed: int) -> None:
        self.layout, self.cfg = layout, cfg
        super().__init__(lambda: SkillDynamics(layout, n_skills, cfg.hidden), cfg, seed)
        dim = layout.gripper_dim + layout.n_slots * layout.object_dim
        self.moments = RunningMoments(dim, cfg.norm_momentum, self.device)

    def log_probs(self, obs: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """log q(s'|s,z_i) [B, K] for every skill with the current model, without gradients."""
        obs, next_obs = obs.to(self.device), next_obs.to(self.device)
        with torch.no_grad():
            target = self.moments.standardise(state_delta(self.layout, obs, next_obs),
                                              self.cfg.var_floor)
            means = self.net.all_skills(self.net.encoder(obs))
            return gaussian_log_prob(target.unsqueeze(-2), means,
                                     delta_weights(self.layout, obs).unsqueeze(-2))

    def relabel(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        """The batch's DADS rewards from q before its step, then one maximum-likelihood step.

        The target moments take in the batch first, so reward and loss see the same targets.
        """
        obs, next_obs = batch["obs"].to(self.device), batch["next_obs"].to(self.device)
        z = batch["skill"].to(self.device).long()
        weight = delta_weights(self.layout, obs)
        delta = state_delta(self.layout, obs, next_obs)
        self.moments.update(delta, weight)
        target = self.moments.standardise(delta, self.cfg.var_floor)
        with torch.enable_grad():
            features = self.net.encoder(obs)
            with torch.no_grad():
                log_q = gaussian_log_prob(target.unsqueeze(-2), self.net.all_skills(features),
                                          weight.unsqueeze(-2))                     # [B, K]
            own = gaussian_log_prob(target, self.net.head(torch.cat(
                [features, nn.functional.one_hot(z, self.net.n_skills).to(features.dtype)], -1)),
                weight)
            loss = -own.mean()
            self.minimise(loss)
        reward = dads_reward(log_q, z)
        return reward, {"dads/loss": loss.item(), "dads/reward": reward.mean().item()}

    def extra_state(self) -> dict[str, Any]:
        return {"moments": self.moments.state_dict()}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        self.moments.load_state_dict(state["moments"])


@register("dads", learner_configs={"dads_dynamics": SkillDynamicsConfig})
class Dads(SkillMethod):
    """DADS as a method adapter (see the module docstring)."""

    pretrains = True
    config = DadsConfig
    name = "dads"

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        objective = DadsReward(info.layout, check_n_skills(self.cfg.n_skills), self.cfg.dynamics,
                               self.objective_seed(seed))
        super().__init__(info, self.cfg.n_skills, self.cfg.sac, self.cfg.dqn, self.cfg.stage,
                         self.skill_seeds(seed), objective)
