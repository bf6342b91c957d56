"""The one off-policy schedule every SAC and DQN piece trains on, and the intrinsic-reward hook
that DIAYN and DADS relabel its batches with."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import torch

from slidebench.core import Transition
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.sac import SACLearner
from slidebench.methods.schema import StageConfig

Batch = dict[str, torch.Tensor]


class IntrinsicReward(Protocol):
    """A learned reward that replaces the environment's reward in a skill's SAC batches.

    `relabel` sees one replay batch (obs, action, next_obs, discount, skill, ...), returns the
    rewards [B] the SAC update should use and, as its own learning step, updates its model on the
    batch. The rewards come from the model before that step (Algorithm 1's order in SLIDE: score,
    then update; DIAYN's implementation does both in one pass on the same minibatch).
    """

    def relabel(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...


class Learner(Protocol):
    """What `OffPolicyTrainer` needs of a learner (SACLearner, DQNLearner)."""

    @property
    def cfg(self) -> Any: ...   # has batch_size

    def update(self, batch: Batch) -> dict[str, float]: ...


class OffPolicyTrainer:
    """A learner trained off-policy from its own replay buffer on the stage's schedule: the one
    schedule of every SAC and DQN piece (the flat SAC baseline, every pre-training, the target
    stage's pi_h and skill finetuning).

    Every transition is stored; from the `warmup`-th step on, each step takes `updates_per_step`
    updates, each on a fresh batch drawn with `rng` (shared with the owner, so the owner's RNG
    stream stays one stream). `store` and `update_once` let an owner interleave two trainers'
    updates (the hierarchy: pi_h's, then the skills'). With a `reward`, each batch's rewards are
    replaced by the intrinsic ones before the update; a table collision stays a terminal state for
    them too (measured, README "What differs from the paper": DIAYN's and DADS's mean intrinsic
    rewards are positive from the start, so ending an episode costs them reward and their skills
    learn to avoid the table; stored as a truncation instead, they collided 5-30x more often).
    """

    def __init__(self, learner: Learner, replay: ReplayBuffer, stage: StageConfig,
                 rng: np.random.Generator, prefix: str, reward: IntrinsicReward | None = None
                 ) -> None:
        self.learner, self.replay, self.stage, self.rng = learner, replay, stage, rng
        self.prefix, self.reward = prefix, reward
        self.steps = 0

    @classmethod
    def for_sac(cls, learner: SACLearner, stage: StageConfig, rng: np.random.Generator,
                prefix: str = "skill/", reward: IntrinsicReward | None = None,
                capacity: int | None = None) -> OffPolicyTrainer:
        """A SAC learner with a replay of its transitions (and their skills, if it has skills);
        `capacity` (default: the stage's) bounds the replay."""
        replay = ReplayBuffer(capacity or stage.replay_capacity, learner.layout.flat_dim,
                              learner.act_dim, {"skill": 1} if learner.n_skills else None)
        return cls(learner, replay, stage, rng, prefix, reward)

    @property
    def ready(self) -> bool:
        """Whether the warmup is over (updates are due from this step on)."""
        return self.steps >= self.stage.warmup

    @property
    def acts_randomly(self) -> bool:
        """Whether this step's action should be uniform at random (`stage.uniform_warmup`, during
        the warmup); only owners that train their SAC from scratch ask."""
        return self.stage.uniform_warmup and not self.ready

    def ends(self, t: Transition) -> bool:
        """Whether `t` is a terminal transition to this trainer's targets: a real end (a table
        collision), or the time limit where `stage.time_limit` is "terminal"."""
        return t.terminated or (t.truncated and self.stage.time_limit == "terminal")

    def store(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
              terminated: bool, **extra: Any) -> None:
        self.replay.add(obs, action, reward, next_obs, terminated, **extra)
        self.steps += 1

    def update_once(self) -> dict[str, float]:
        """One update on a fresh batch; its metrics, prefixed, then the reward's."""
        batch = self.replay.sample(self.learner.cfg.batch_size, self.rng)
        extra_metrics: dict[str, float] = {}
        if self.reward is not None:
            batch["reward"], extra_metrics = self.reward.relabel(batch)
        return {**{f"{self.prefix}{k}": v for k, v in self.learner.update(batch).items()},
                **extra_metrics}

    def observe(self, t: Transition, skill: int | None) -> dict[str, float]:
        """Store one transition and, past the warmup, update; returns the last update's metrics."""
        self.store(t.obs, t.action, t.reward, t.next_obs, self.ends(t),
                   **({} if skill is None else {"skill": skill}))
        metrics: dict[str, float] = {}
        if self.ready:
            for _ in range(self.stage.updates_per_step):
                metrics = self.update_once()
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """The replay buffer and the step counter (the learner and the RNG belong to the owner)."""
        return {"replay": self.replay.state_dict(), "steps": self.steps}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.replay.load_state_dict(state["replay"])
        self.steps = state["steps"]
