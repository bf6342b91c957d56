"""The task discriminator q(z|tau; theta_q) of SLIDE, its loss and its learner.

Paper, "Learning to Generate Diverse Tasks" and Fig. 4: q approximates the posterior p(z|tau) from
the whole trajectory (states, actions and rewards, not only the next state as in DIAYN). It encodes
the initial state with phi_init and every time step with phi_step, merges the steps and predicts
the skill index. "Implementation Details": adapted from APT-Gen, each modality of a step is encoded
separately and the encodings are concatenated; 64-unit layers. It is trained by cross-entropy on the
z that produced each trajectory, and log q(z|tau) is the inter-skill diversity term of the
generator's objective.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from slidebench.core import ObsLayout
from slidebench.learners.nets import NetworkConfig, ObjectCentricEncoder, mlp
from slidebench.learners.trajectories import Trajectories


class TaskDiscriminator(nn.Module):
    """Trajectory batch -> logits [B, n_skills] over the skill that produced each trajectory.

    phi_step per step t (APT-Gen style): s_t and s_{t+1} through one shared object-centric encoder,
    a_t and r_t each through a linear layer with a ReLU, the four concatenated and mixed by one
    64-unit layer. The mixing layer sits before pooling so that a step's feature can relate its
    action to its state change (after a mean, the four parts would only be seen as separate
    averages); the ReLU after each linear layer matters for the same reason (a linear map commutes
    with the mean). Steps are merged by a masked mean over the valid steps (episodes may end before
    T), then concatenated with phi_init(s_0) and classified by an MLP.
    Sharing the state encoder between s_t and s_{t+1} is our choice: it halves the encoder's
    parameters and lets one pass over the T+1 observations serve both.
    """

    def __init__(self, layout: ObsLayout, act_dim: int, n_skills: int, hidden: int = 64) -> None:
        super().__init__()
        self.layout = layout
        init_encoder = ObjectCentricEncoder(layout, hidden)
        self.phi_init = nn.Sequential(init_encoder, mlp(init_encoder.out_dim, hidden, hidden, 1),
                                      nn.ReLU())
        self.state_encoder = ObjectCentricEncoder(layout, hidden)
        self.action_encoder = nn.Sequential(nn.Linear(act_dim, hidden), nn.ReLU())
        self.reward_encoder = nn.Sequential(nn.Linear(1, hidden), nn.ReLU())
        step_in = 2 * self.state_encoder.out_dim + 2 * hidden
        self.step_mix = nn.Sequential(nn.Linear(step_in, hidden), nn.ReLU())
        self.head = mlp(2 * hidden, hidden, n_skills, layers=1)

    def forward(self, traj: Trajectories) -> torch.Tensor:
        obs, actions = traj["obs"], traj["actions"]
        rewards, mask = traj["rewards"], traj["step_mask"]
        states = self.state_encoder(obs)                                 # [B, T+1, S]
        step = torch.cat([states[:, :-1], self.action_encoder(actions),
                          self.reward_encoder(rewards.unsqueeze(-1)), states[:, 1:]], dim=-1)
        step = self.step_mix(step)                                       # [B, T, H]
        m = mask.unsqueeze(-1)
        pooled = (step * m).sum(1) / m.sum(1).clamp(min=1.0)
        return self.head(torch.cat([self.phi_init(obs[:, 0]), pooled], dim=-1))


def discriminator_loss(logits: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of q(.|tau) against the skill z that was sampled for the episode (paper)."""
    return F.cross_entropy(logits, z)


def skill_log_prob(logits: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """log q(z|tau) [B] of the given skills from logits [B, K]."""
    return logits.log_softmax(-1).gather(-1, z.unsqueeze(-1)).squeeze(-1)


@dataclass(frozen=True)
class DiscriminatorConfig(NetworkConfig):
    """Hyper-parameters of the task discriminator's learner."""

    batch_size: int = 128
    """Trajectories per update, for the caller's minibatches (paper: batch size 128)."""


class DiscriminatorLearner:
    """Owns q and its Adam optimiser: log q(z|tau) for the generator, and cross-entropy updates."""

    def __init__(self, layout: ObsLayout, act_dim: int, n_skills: int,
                 cfg: DiscriminatorConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg or DiscriminatorConfig()
        self.device = torch.device(self.cfg.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.net = TaskDiscriminator(layout, act_dim, n_skills, self.cfg.hidden)
        self.net.to(self.device)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=self.cfg.lr,
                                          betas=self.cfg.betas, eps=self.cfg.eps, fused=True)

    def _inputs(self, traj: Mapping[str, torch.Tensor], z: torch.Tensor
                ) -> tuple[Trajectories, torch.Tensor]:
        moved = {k: torch.as_tensor(traj[k], device=self.device).float()
                 for k in ("obs", "actions", "rewards", "step_mask")}
        return moved, torch.as_tensor(z, device=self.device).long()

    def log_prob(self, traj: Mapping[str, torch.Tensor], z: torch.Tensor) -> torch.Tensor:
        """log q(z|tau) [B] with the current weights, without gradients (a score for g)."""
        return self.score(traj, z)[0]

    def score(self, traj: Mapping[str, torch.Tensor], z: torch.Tensor
              ) -> tuple[torch.Tensor, torch.Tensor]:
        """(log q(z|tau) [B], whether q's most likely skill is z [B]) with the current weights,
        without gradients: SLIDE scores each episode with it before q has trained on it."""
        traj, z = self._inputs(traj, z)
        with torch.no_grad():
            logits = self.net(traj)
        return skill_log_prob(logits, z), logits.argmax(-1) == z

    def update(self, traj: Mapping[str, torch.Tensor], z: torch.Tensor) -> dict[str, float]:
        """One Adam step on the cross-entropy; loss and accuracy of this (training) batch, measured
        before the step."""
        traj, z = self._inputs(traj, z)
        logits = self.net(traj)
        loss = discriminator_loss(logits, z)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        accuracy = (logits.argmax(-1) == z).float().mean()
        return {"loss": loss.item(), "accuracy": accuracy.item()}

    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep copy) of the weights and the optimiser state."""
        return copy.deepcopy({"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict()})

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
