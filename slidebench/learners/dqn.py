"""Double DQN (van Hasselt et al. 2016): SLIDE's high-level policy pi_h(z|s) over K skills.

At every environment step pi_h picks one skill index z, whose skill policy then takes that one
step (paper, "Background": pi_h selects a skill at each time step); the transition
(s, z, r, s', discount) goes to replay. The Q-network is the same
object-centric encoder as the skills' networks plus an MLP head with one output per skill.
Double DQN picks the next action with the online network and evaluates it with the target
network, which removes most of Q-learning's overestimation.

Like `sac.py`, the update is one pure function of (parameters, target, Adam state, batch) that
runs eagerly or compiled as one graph (the pieces in `flat.py`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from slidebench.core import ObsLayout
from slidebench.learners.flat import (
    CompiledOrEager,
    FlatAdam,
    Params,
    ParamVector,
    Tensor,
    adam_step,
    leaves,
)
from slidebench.learners.nets import NetworkConfig, ObjectCentricEncoder, mlp


@dataclass(frozen=True)
class DQNConfig(NetworkConfig):
    """Hyperparameters of the high-level Double DQN (sources in each field's docstring)."""

    batch_size: int = 128
    """Transitions per gradient update (paper, "Implementation Details")."""
    gamma: float = 0.99
    """Discount per high-level step (our choice: tasks last a handful of skill calls, so a long
    horizon costs nothing and keeps the later placements of multi-object tasks visible)."""
    epsilon_start: float = 1.0
    """Exploration rate at the first scheduled step (our choice: start fully random, the usual
    DQN schedule)."""
    epsilon_end: float = 0.05
    """Exploration rate after the decay (our choice: keeps trying every skill now and then)."""
    epsilon_decay: float = 0.1
    """Fraction of the target stage's iterations over which epsilon decays linearly from start to
    end (our choice, SB3's DQN default `exploration_fraction`): 80k steps (4,000 episodes) at the
    paper's 800k, 500 at `mini`. A fixed step count would mean 0.25% of the paper's stage at one
    scale and 40% at another."""
    huber_delta: float = 1.0
    """Huber loss threshold (our choice, as in Mnih et al. 2015: beyond it the TD error's
    gradient is clipped, so rare large task rewards do not swamp the update)."""
    target_period: int = 2_000
    """Updates between hard copies of the online network into the target network (van Hasselt et
    al. 2016 and Mnih et al. 2015 copy periodically; the period is our choice, measured). Double
    DQN removes the max's overestimation only while the target network that evaluates the online
    argmax differs from the online one: a Polyak-averaged target (rate 0.005) barely does, and with
    64 skills and noisy per-step rewards the max's bias compounded over the 1 / (1 - gamma) = 100
    step horizon (README, "What differs from the paper": mean Q 3.3 vs 0.6 with this period on
    replayed data whose true value is 0). Shorter periods propagate value faster but keep more of
    the bias (500: 2.5)."""
    clip_target: bool = True
    """Clip each TD target to [-B, B], B the most the target task can pay (`EnvInfo.return_bound`;
    our choice, because no true Q lies outside it). Without it, the rare states far from the rest
    of the replay (the fingertip low in a corner of the workspace) bootstrap off their own
    near-copies in the next step and climb without bound: in SLIDE's paper-budget PushEnv-A run
    the Q of 0.05% of the replay reached 1.5e7, and on the other states the network's last hidden
    layer was dead, so pi_h's Q was one constant vector and it picked one skill everywhere. The
    clip bounds Q; it does not remove the overestimation below the bound (README, "What differs
    from the paper")."""
    compile: bool = False
    """Compile the whole update with torch.compile (fullgraph); falls back to eager on failure."""


def linear_epsilon(step: int, start: float, end: float, decay_steps: int) -> float:
    """Exploration rate after `step` steps: linear from start to end, then constant."""
    if decay_steps <= 0:
        return end
    return start + (end - start) * min(step / decay_steps, 1.0)


def double_dqn_target(
    reward: Tensor, discount: Tensor, q_next_online: Tensor, q_next_target: Tensor, gamma: float,
    bound: float = math.inf,
) -> Tensor:
    """r + gamma * d * Q_target(s', argmax_a Q_online(s', a)) (van Hasselt et al. 2016, eq. 4),
    clipped to [-bound, bound]."""
    best = q_next_online.argmax(dim=-1, keepdim=True)
    y = reward + gamma * discount * q_next_target.gather(-1, best).squeeze(-1)
    return y.clamp(-bound, bound) if math.isfinite(bound) else y


def dqn_loss(q_taken: Tensor, target: Tensor, huber_delta: float) -> Tensor:
    """Mean Huber loss between Q(s, a) and its (gradient-free) target."""
    return F.huber_loss(q_taken, target, delta=huber_delta)


class QNetwork(nn.Module):
    """Observation -> one Q value per skill."""

    def __init__(self, layout: ObsLayout, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.encoder = ObjectCentricEncoder(layout, hidden)
        self.head = mlp(self.encoder.out_dim, hidden, n_actions)


class DQNLearner:
    """Double DQN over flat observations (`ObsLayout.flatten`) and `n_actions` discrete actions.

    `stage_steps` is the length of the stage it acts in (calls to `act` with the schedule), which
    `DQNConfig.epsilon_decay` is a fraction of. `value_bound` is the most the task can pay, which
    TD targets are clipped to under `DQNConfig.clip_target` (infinite: no clipping).

    `update` takes a batch dict with obs, action (integer indices, [B] or [B, 1], any dtype),
    reward, next_obs and discount, and returns scalar metrics.
    """

    def __init__(self, layout: ObsLayout, n_actions: int, cfg: DQNConfig, seed: int,
                 stage_steps: int = 0, value_bound: float = math.inf) -> None:
        self.layout = layout
        self.n_actions = n_actions
        self.cfg = cfg
        self.epsilon_decay_steps = round(cfg.epsilon_decay * stage_steps)
        self.target_bound = value_bound if cfg.clip_target else math.inf
        self.device = torch.device(cfg.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(np.random.SeedSequence(seed).generate_state(1)[0]))
            net = QNetwork(layout, n_actions, cfg.hidden)
        self._net = ParamVector({"encoder": net.encoder, "head": net.head})
        for m in self._net.modules.values():
            m.to(self.device).requires_grad_(False)
        self._theta = self._net.pack().to(self.device)
        self._target = self._theta.clone()
        self._adam = FlatAdam(self._theta, cfg.lr, cfg.betas)
        self.act_steps = 0  # calls to `act` on the epsilon schedule
        self._update_fn = CompiledOrEager(self._update, cfg.compile)
        self._q_fn = CompiledOrEager(self._greedy_q, cfg.compile, grad=False)

    @property
    def compiled(self) -> bool:
        """Whether updates and Q evaluations run compiled (False when eager by config or after a
        fallback)."""
        return self._update_fn.compiled and self._q_fn.compiled

    @property
    def epsilon(self) -> float:
        """The scheduled exploration rate for the next `act(..., epsilon=None)`."""
        cfg = self.cfg
        return linear_epsilon(self.act_steps, cfg.epsilon_start, cfg.epsilon_end,
                              self.epsilon_decay_steps)

    def q_values(self, obs_flat: np.ndarray) -> np.ndarray:
        """Q values [n_actions] for one flat observation, or [n, n_actions] for n of them."""
        obs = torch.as_tensor(np.asarray(obs_flat), dtype=torch.float32, device=self.device)
        q = self._q_fn(self._theta, obs.reshape(-1, self.layout.flat_dim))
        return q.reshape(*obs.shape[:-1], self.n_actions).cpu().numpy()

    def act(self, obs_flat: np.ndarray, epsilon: float | None, rng: np.random.Generator) -> int:
        """Epsilon-greedy skill index for one observation.

        `epsilon=None` follows the configured schedule and advances it by one step (training);
        pass a number, e.g. 0.0 for greedy evaluation, to leave the schedule alone. Greedy acting
        draws nothing from `rng`, so evaluation leaves the training streams where they were.
        """
        if epsilon is None:
            epsilon = self.epsilon
            self.act_steps += 1
        if epsilon > 0.0 and rng.random() < epsilon:
            return int(rng.integers(self.n_actions))
        return int(np.argmax(self.q_values(obs_flat)))

    def update(self, batch: Mapping[str, Tensor]) -> dict[str, float]:
        """One gradient step on the Huber TD loss; every `target_period` steps the target network
        becomes a copy of the online one.

        Returns loss and q_mean (mean Q of the batch's actions, before the step).
        """
        adam = self._adam.scalars()
        action = batch["action"].to(self.device).reshape(-1).long()
        if int(action.min()) < 0 or int(action.max()) >= self.n_actions:
            raise ValueError(f"actions must be skill indices in [0, {self.n_actions})")
        out = self._update_fn(
            self._theta, self._target, self._adam.exp_avg, self._adam.exp_avg_sq, adam,
            batch["obs"].to(self.device), action, batch["reward"].to(self.device),
            batch["next_obs"].to(self.device), batch["discount"].to(self.device),
        )
        self._theta, self._adam.exp_avg, self._adam.exp_avg_sq, metrics = out
        if self._adam.step % self.cfg.target_period == 0:
            self._target = self._theta.clone()
        loss, q_mean = metrics.tolist()
        return {"loss": loss, "q_mean": q_mean}

    def _update(
        self, theta: Tensor, target: Tensor, exp_avg: Tensor, exp_avg_sq: Tensor, adam: Tensor,
        obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, discount: Tensor,
    ) -> tuple[Tensor, ...]:
        """The pure update: new (theta, exp_avg, exp_avg_sq) and metrics [2]."""
        cfg = self.cfg
        theta = theta.detach().requires_grad_(True)
        params = self._net.unflatten(theta)
        with torch.no_grad():
            y = double_dqn_target(reward, discount, self._q(params, next_obs),
                                  self._q(self._net.unflatten(target), next_obs), cfg.gamma,
                                  self.target_bound)
        q_taken = self._q(params, obs).gather(-1, action.unsqueeze(-1)).squeeze(-1)
        loss = dqn_loss(q_taken, y, cfg.huber_delta)
        grads = torch.autograd.grad(loss, leaves(params))
        with torch.no_grad():
            grad = torch.cat([g.reshape(-1) for g in grads])
            theta, exp_avg, exp_avg_sq = adam_step(
                theta.detach(), grad, exp_avg, exp_avg_sq, adam, cfg.betas, cfg.eps)
            metrics = torch.stack([loss, q_taken.mean()]).detach()
        return theta, exp_avg, exp_avg_sq, metrics

    def _q(self, params: Params, obs: Tensor) -> Tensor:
        return self._net.call("head", params, self._net.call("encoder", params, obs))

    def _greedy_q(self, theta: Tensor, obs: Tensor) -> Tensor:
        """The pure Q evaluation behind `q_values` (compiled like the update)."""
        return self._q(self._net.unflatten(theta), obs)

    def state_dict(self) -> dict[str, Any]:
        """Q-network, target network, Adam state and the exploration schedule, as copies."""
        return {
            "q_network": self._net.named(self._theta),
            "target_network": self._net.named(self._target),
            "adam": self._adam.state_dict(),
            "act_steps": self.act_steps,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a `state_dict` of a learner with the same layout and number of actions."""
        theta = self._net.from_named(state["q_network"]).to(self.device)
        self._adam.load_state_dict(state["adam"], theta)
        self._theta = theta
        self._target = self._net.from_named(state["target_network"]).to(self.device)
        self.act_steps = int(state["act_steps"])
