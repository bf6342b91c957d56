"""Soft actor-critic (Haarnoja et al. 2018), optionally conditioned on a discrete skill z.

The low-level skills of SLIDE are one SAC agent whose actor and critics see the one-hot skill index
concatenated to the encoded observation (K = 0 gives plain, unconditioned SAC). The policy's actions
live in [-1, 1] through a tanh-squashed Gaussian; with `action_bounds` (the env's action spec)
`act` returns and `update` takes actions in those bounds, mapped affinely (TidyEnv's finger command
is in [0, 1]: unmapped, half of the policy's range would clip to "fully open"). The entropy
temperature is learnt towards -act_dim.

The update is written functionally so that it can be compiled as one graph (PERFORMANCE_NOTES:
`torch.optim` always breaks the graph). All trainable numbers -- actor, twin critics and
log(alpha) -- live end to end in one flat vector `theta`; the modules are shape templates called
through `torch.func.functional_call`. One update is a pure function of (theta, critic targets,
Adam moments, Adam step scalars, batch, noise) returning their new values, with Adam and polyak
averaging written out on tensors. The three losses are evaluated at the pre-update parameters and
differentiated in one backward pass: the critic target is computed without gradient, the actor
sees the critics through detached parameters and features, and the temperature loss sees a
detached log-probability, so each loss only reaches its own parameters. The eager path runs the
very same function uncompiled.

The flat-vector helpers, the functional Adam and `CompiledOrEager` live in `flat.py`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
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
from slidebench.learners.nets import NetworkConfig, ObjectCentricEncoder, mlp, mlp_on_parts

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


@dataclass(frozen=True)
class SACConfig(NetworkConfig):
    """Hyperparameters of the SAC learner (sources in each field's docstring); `lr` serves actor,
    critics and temperature (the paper's value is also the SAC paper's)."""

    batch_size: int = 128
    """Transitions per gradient update (paper, "Implementation Details")."""
    gamma: float = 0.99
    """Discount of the skill MDP (SAC paper)."""
    tau: float = 0.005
    """Polyak rate of the critic targets, per update (SAC paper)."""
    init_alpha: float = 0.1
    """Initial entropy temperature (our choice; SB3 and CleanRL start at 1.0, an entropy bonus
    that outweighs per-step distance rewards of a few centimetres until alpha has decayed)."""
    target_entropy: float | None = None
    """Entropy the temperature is tuned towards; None means -act_dim (SAC paper, v2)."""
    entropy_reward: bool = True
    """Add the entropy bonus -alpha * log pi(a'|s') to the critic's target (the SAC paper's soft
    backup); false keeps it in the actor's loss only (as in Yu, Zhang & Xu 2022, "Do you need the
    entropy reward (in practice)?"). Where a terminal state ends a stream of negative bonuses it
    pays for ending episodes (tests/test_sac.py), but that is not what makes SLIDE's PushEnv
    skills crash into the table: without the bonus they started sooner (mean episode 9 steps at
    100-125k iterations against 20 with it; README, "Paper-budget spot check")."""
    log_std_bounds: tuple[float, float] = (-5.0, 2.0)
    """Range the actor's log-std is squashed into with a tanh (CleanRL's values)."""
    compile: bool = False
    """Compile the whole update with torch.compile (fullgraph, C++ wrapper): 20-80 s the first
    time on 2 cores, 3-7 s from a warm inductor cache, then ~4x the eager update rate. Falls
    back to eager, with a warning, if compiling fails."""


# ---------------------------------------------------------------------------------------------
# Networks and pure loss functions


class Actor(nn.Module):
    """Observation (+ skill one-hot) -> mean and raw log-std of a Gaussian over actions."""

    def __init__(self, layout: ObsLayout, act_dim: int, n_skills: int, hidden: int) -> None:
        super().__init__()
        self.encoder = ObjectCentricEncoder(layout, hidden)
        self.head = mlp(self.encoder.out_dim + n_skills, hidden, 2 * act_dim)


class Critic(nn.Module):
    """Observation (+ skill one-hot) and action -> Q value."""

    def __init__(self, layout: ObsLayout, act_dim: int, n_skills: int, hidden: int) -> None:
        super().__init__()
        self.encoder = ObjectCentricEncoder(layout, hidden)
        self.head = mlp(self.encoder.out_dim + n_skills + act_dim, hidden, 1)


def squashed_gaussian(
    mean: Tensor, raw_log_std: Tensor, noise: Tensor, log_std_bounds: tuple[float, float]
) -> tuple[Tensor, Tensor]:
    """Reparameterised sample a = tanh(mean + std * noise) in [-1, 1] and its log-density.

    The log-std is squashed into its bounds with a tanh (CleanRL); the tanh correction
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) is the numerically stable form (SAC paper,
    appendix C).
    """
    low, high = log_std_bounds
    log_std = low + 0.5 * (high - low) * (torch.tanh(raw_log_std) + 1.0)
    u = mean + log_std.exp() * noise
    gaussian = (-0.5 * noise.square() - log_std - _HALF_LOG_2PI).sum(-1)
    correction = (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
    return torch.tanh(u), gaussian - correction


def soft_target(
    reward: Tensor, discount: Tensor, q1_next: Tensor, q2_next: Tensor, next_log_prob: Tensor,
    alpha: Tensor, gamma: float,
) -> Tensor:
    """Soft Bellman target r + gamma * d * (min_i Q_i'(s', a') - alpha * log pi(a'|s'))."""
    return reward + gamma * discount * (torch.minimum(q1_next, q2_next) - alpha * next_log_prob)


def critic_loss(q1: Tensor, q2: Tensor, target: Tensor) -> Tensor:
    """Sum over the twin critics of 1/2 the mean squared soft Bellman error (SAC paper, eq. 5)."""
    return 0.5 * (q1 - target).square().mean() + 0.5 * (q2 - target).square().mean()


def actor_loss(log_prob: Tensor, q1_pi: Tensor, q2_pi: Tensor, alpha: Tensor) -> Tensor:
    """E[alpha * log pi(a|s) - min_i Q_i(s, a)], a ~ pi (SAC paper, eq. 7, with twin critics)."""
    return (alpha * log_prob - torch.minimum(q1_pi, q2_pi)).mean()


def alpha_loss(log_alpha: Tensor, log_prob: Tensor, target_entropy: float) -> Tensor:
    """E[-log(alpha) * (log pi(a|s) + target_entropy)] (SAC v2 paper, eq. 18, on log alpha)."""
    return -(log_alpha * (log_prob + target_entropy)).mean()


def _parts(features: Tensor, skill_onehot: Tensor | None, *rest: Tensor) -> list[Tensor]:
    """A head's input parts in column order: features, skill one-hot (if any), the rest."""
    return [features, *([] if skill_onehot is None else [skill_onehot]), *rest]


# ---------------------------------------------------------------------------------------------
# The learner


class SACLearner:
    """SAC agent over flat observations (`ObsLayout.flatten`), conditioned on K skills.

    `update` takes a batch dict with obs, action, reward, next_obs, discount and, when
    n_skills > 0, an integer `skill` column; it returns scalar metrics.
    """

    def __init__(
        self, layout: ObsLayout, act_dim: int, n_skills: int, cfg: SACConfig, seed: int,
        action_bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.layout = layout
        self.act_dim = act_dim
        self.n_skills = n_skills
        self.cfg = cfg
        self.device = torch.device(cfg.device)
        self.target_entropy = (-float(act_dim) if cfg.target_entropy is None
                               else cfg.target_entropy)
        init_seed, update_seed, act_seed = np.random.SeedSequence(seed).generate_state(3)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(init_seed))
            actor = Actor(layout, act_dim, n_skills, cfg.hidden)
            critics = [Critic(layout, act_dim, n_skills, cfg.hidden) for _ in range(2)]
        self._actor = ParamVector({"encoder": actor.encoder, "head": actor.head})
        self._critics = ParamVector({
            "encoder1": critics[0].encoder, "head1": critics[0].head,
            "encoder2": critics[1].encoder, "head2": critics[1].head,
        })
        for vec in (self._actor, self._critics):
            for m in vec.modules.values():
                m.to(self.device).requires_grad_(False)
        log_alpha = torch.tensor([math.log(cfg.init_alpha)])
        theta = torch.cat([self._actor.pack(), self._critics.pack(), log_alpha]).to(self.device)
        self._theta = theta
        self._target = theta[self._actor.size:self._actor.size + self._critics.size].clone()
        self._adam = FlatAdam(theta, cfg.lr, cfg.betas)
        self._update_gen = torch.Generator(self.device).manual_seed(int(update_seed))
        self._act_gen = torch.Generator(self.device).manual_seed(int(act_seed))
        self._skill_ids = torch.arange(n_skills, device=self.device)
        self._bounds: tuple[Tensor, Tensor] | None = None
        if action_bounds is not None:
            low, high = (np.broadcast_to(np.asarray(b, np.float32), (act_dim,)).copy()
                         for b in action_bounds)
            if not (low < high).all():
                raise ValueError(f"action_bounds: need low < high, got {low} and {high}")
            if not ((low == -1.0).all() and (high == 1.0).all()):   # [-1, 1]: nothing to map
                self._bounds = (torch.as_tensor(low, device=self.device),
                                torch.as_tensor(high, device=self.device))
        self._update_fn = CompiledOrEager(self._update, cfg.compile)
        self._act_fn = CompiledOrEager(self._act, cfg.compile, grad=False)

    @property
    def compiled(self) -> bool:
        """Whether updates and acting run compiled (False when eager by config or after a
        fallback)."""
        return self._update_fn.compiled and self._act_fn.compiled

    @property
    def alpha(self) -> float:
        """Current entropy temperature."""
        return float(self._theta[-1].exp())

    # -- acting --------------------------------------------------------------------------------

    def act(
        self, obs_flat: np.ndarray, skill: int | None, deterministic: bool,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Action in [-1, 1]^act_dim for one flat observation, e.g. one environment step.

        Stochastic actions draw their noise from `rng` when given, otherwise from the learner's
        own seeded generator (part of `state_dict`), so runs repeat exactly.
        """
        skills = None if skill is None else np.asarray([skill])
        return self.act_batch(np.asarray(obs_flat)[None], skills, deterministic, rng)[0]

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """An action uniform over the action bounds (SAC's warmup exploration), drawn from `rng`."""
        action = torch.as_tensor(rng.uniform(-1.0, 1.0, self.act_dim), dtype=torch.float32,
                                 device=self.device)
        return self._to_bounds(action).cpu().numpy()

    def act_batch(
        self, obs_flat: np.ndarray, skills: Sequence[int] | np.ndarray | None,
        deterministic: bool, rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Actions [n, act_dim] for n flat observations [n, obs_dim] (and n skill indices)."""
        obs = torch.as_tensor(obs_flat, dtype=torch.float32, device=self.device)
        skill = self._skill_tensor(skills, len(obs))
        shape = (len(obs), self.act_dim)
        if deterministic:
            noise = torch.zeros(shape, device=self.device)
        elif rng is None:
            noise = torch.randn(shape, generator=self._act_gen, device=self.device)
        else:
            noise = torch.as_tensor(rng.standard_normal(shape), dtype=torch.float32,
                                    device=self.device)
        action = self._act_fn(self._theta[:self._actor.size], obs, skill, noise)
        return self._to_bounds(action).cpu().numpy()

    def _to_bounds(self, action: Tensor) -> Tensor:
        """Policy actions in [-1, 1] mapped affinely onto the env's action bounds."""
        if self._bounds is None:
            return action
        low, high = self._bounds
        return low + (action + 1.0) * 0.5 * (high - low)

    def _act(self, actor_theta: Tensor, obs: Tensor, skill: Tensor | None, noise: Tensor
             ) -> Tensor:
        """The pure policy: tanh(mean + std * noise); zero noise gives the deterministic action
        tanh(mean) exactly, so one (compiled) graph serves both."""
        mean, raw_log_std = self._actor_out(self._actor.unflatten(actor_theta), obs,
                                            self._one_hot(skill))
        return squashed_gaussian(mean, raw_log_std, noise, self.cfg.log_std_bounds)[0]

    # -- learning ------------------------------------------------------------------------------

    def update(self, batch: Mapping[str, Tensor]) -> dict[str, float]:
        """One gradient step on actor, critics and temperature, then polyak-average the targets.

        Returns critic_loss, actor_loss, alpha (the temperature used in this step's losses) and
        entropy (the batch estimate of -log pi).
        """
        obs = batch["obs"].to(self.device)
        noise = torch.randn((2, obs.shape[0], self.act_dim), generator=self._update_gen,
                            device=self.device)
        skill = None
        if self.n_skills:
            skill = batch["skill"].to(self.device)
            if int(skill.min()) < 0 or int(skill.max()) >= self.n_skills:
                raise ValueError(f"skill indices must lie in [0, {self.n_skills})")
        adam = self._adam.scalars()
        action = batch["action"].to(self.device)
        if self._bounds is not None:   # back to the policy's [-1, 1]
            low, high = self._bounds
            action = (action - low) * (2.0 / (high - low)) - 1.0
        out = self._update_fn(
            self._theta, self._target, self._adam.exp_avg, self._adam.exp_avg_sq, adam,
            obs, action, batch["reward"].to(self.device),
            batch["next_obs"].to(self.device), batch["discount"].to(self.device), skill, noise,
        )
        self._theta, self._target, self._adam.exp_avg, self._adam.exp_avg_sq, metrics = out
        critic, actor, alpha, entropy = metrics.tolist()
        return {"critic_loss": critic, "actor_loss": actor, "alpha": alpha, "entropy": entropy}

    def _update(
        self, theta: Tensor, target: Tensor, exp_avg: Tensor, exp_avg_sq: Tensor, adam: Tensor,
        obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, discount: Tensor,
        skill: Tensor | None, noise: Tensor,
    ) -> tuple[Tensor, ...]:
        """The pure update: new (theta, target, exp_avg, exp_avg_sq) and metrics [4]."""
        cfg = self.cfg
        n_actor, n_critic = self._actor.size, self._critics.size
        theta = theta.detach().requires_grad_(True)
        actor_p = self._actor.unflatten(theta[:n_actor])
        critic_p = self._critics.unflatten(theta[n_actor:n_actor + n_critic])
        log_alpha = theta[-1]
        alpha = log_alpha.detach().exp()
        onehot = self._one_hot(skill)

        with torch.no_grad():
            next_action, next_log_prob = self._sample(actor_p, next_obs, onehot, noise[0])
            target_p = self._critics.unflatten(target)
            tq1, tq2 = self._q(target_p, *self._features(target_p, next_obs), next_action, onehot)
            backup_alpha = alpha if cfg.entropy_reward else torch.zeros_like(alpha)
            y = soft_target(reward, discount, tq1, tq2, next_log_prob, backup_alpha, cfg.gamma)

        f1, f2 = self._features(critic_p, obs)
        q1, q2 = self._q(critic_p, f1, f2, action, onehot)
        loss_q = critic_loss(q1, q2, y)

        pi_action, log_prob = self._sample(actor_p, obs, onehot, noise[1])
        frozen = {key: {n: t.detach() for n, t in p.items()} for key, p in critic_p.items()}
        q1_pi, q2_pi = self._q(frozen, f1.detach(), f2.detach(), pi_action, onehot)
        loss_pi = actor_loss(log_prob, q1_pi, q2_pi, alpha)
        loss_alpha = alpha_loss(log_alpha, log_prob.detach(), self.target_entropy)

        grads = torch.autograd.grad(
            loss_q + loss_pi + loss_alpha, leaves(actor_p) + leaves(critic_p) + [log_alpha])
        with torch.no_grad():
            grad = torch.cat([g.reshape(-1) for g in grads])
            theta, exp_avg, exp_avg_sq = adam_step(
                theta.detach(), grad, exp_avg, exp_avg_sq, adam, cfg.betas, cfg.eps)
            target = target.lerp(theta[n_actor:n_actor + n_critic], cfg.tau)
            metrics = torch.stack([loss_q, loss_pi, alpha, -log_prob.mean()]).detach()
        return theta, target, exp_avg, exp_avg_sq, metrics

    # -- network pieces ------------------------------------------------------------------------

    def _actor_out(
        self, params: Params, obs: Tensor, onehot: Tensor | None
    ) -> tuple[Tensor, Tensor]:
        features = self._actor.call("encoder", params, obs)
        head = mlp_on_parts(self._actor.modules["head"], params["head"], _parts(features, onehot))
        mean, raw_log_std = head.chunk(2, dim=-1)
        return mean, raw_log_std

    def _sample(
        self, params: Params, obs: Tensor, onehot: Tensor | None,
        noise: Tensor,
    ) -> tuple[Tensor, Tensor]:
        mean, raw_log_std = self._actor_out(params, obs, onehot)
        return squashed_gaussian(mean, raw_log_std, noise, self.cfg.log_std_bounds)

    def _features(
        self, params: Params, obs: Tensor
    ) -> tuple[Tensor, Tensor]:
        """Both critics' observation encodings (they do not depend on the action, so the actor
        loss reuses the critic loss's encodings)."""
        return (self._critics.call("encoder1", params, obs),
                self._critics.call("encoder2", params, obs))

    def _q(
        self, params: Params, f1: Tensor, f2: Tensor,
        action: Tensor, onehot: Tensor | None,
    ) -> tuple[Tensor, Tensor]:
        q1 = mlp_on_parts(self._critics.modules["head1"], params["head1"],
                          _parts(f1, onehot, action))
        q2 = mlp_on_parts(self._critics.modules["head2"], params["head2"],
                          _parts(f2, onehot, action))
        return q1.squeeze(-1), q2.squeeze(-1)

    def _skill_tensor(self, skills: Sequence[int] | np.ndarray | None, n: int) -> Tensor | None:
        if (skills is None) != (self.n_skills == 0):
            raise ValueError(f"this learner has {self.n_skills} skills; got skills={skills!r}")
        if skills is None:
            return None
        t = torch.as_tensor(np.asarray(skills), dtype=torch.int64, device=self.device).reshape(-1)
        if len(t) != n or bool(((t < 0) | (t >= self.n_skills)).any()):
            raise ValueError(f"need {n} skill indices in [0, {self.n_skills}), got {skills!r}")
        return t

    def _one_hot(self, skill: Tensor | None) -> Tensor | None:
        if skill is None:
            return None
        return (skill.reshape(-1, 1) == self._skill_ids).to(torch.float32)

    # -- checkpoints ---------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Networks, critic targets, Adam state, log(alpha) and both generators, as copies."""
        n_actor, n_critic = self._actor.size, self._critics.size
        return {
            "actor": self._actor.named(self._theta[:n_actor]),
            "critics": self._critics.named(self._theta[n_actor:n_actor + n_critic]),
            "critic_targets": self._critics.named(self._target),
            "log_alpha": self._theta[-1].clone(),
            "adam": self._adam.state_dict(),
            "update_generator": self._update_gen.get_state(),
            "act_generator": self._act_gen.get_state(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a `state_dict` of a learner with the same layout, action and skill sizes."""
        theta = torch.cat([
            self._actor.from_named(state["actor"]), self._critics.from_named(state["critics"]),
            state["log_alpha"].reshape(1),
        ]).to(self.device)
        self._adam.load_state_dict(state["adam"], theta)
        self._theta = theta
        self._target = self._critics.from_named(state["critic_targets"]).to(self.device)
        self._update_gen.set_state(state["update_generator"])
        self._act_gen.set_state(state["act_generator"])
