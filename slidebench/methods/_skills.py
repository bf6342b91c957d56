"""Pieces shared by the method adapters: config sections, the SAC update schedule, skill methods.

Every method is composed from the same learners (slidebench/learners/sac.py, dqn.py, hierarchy.py); what
differs is which reward the skills learn from before the target stage. This module holds the parts
that would otherwise be retyped in every adapter:

- `HierarchyConfig`: the learner sections of every method whose target stage is the shared
  hierarchy (the skills' SAC, pi_h's DQN), which each such method's config extends.
- `SACTrainer`: one SAC learner fed from its own replay on the stage's schedule (add every step;
  after `warmup` steps, `updates_per_step` updates on fresh uniform batches), with an optional
  `IntrinsicReward` that relabels each batch's rewards (DIAYN, DADS). SLIDE's and Uniform's
  pre-training, DIAYN's and DADS's pre-training and the flat SAC baseline all run through it.
- `NetworkReward`: the body of an `IntrinsicReward` with one seeded network and its Adam optimiser,
  checkpointed with them (DIAYN's q(z|s), DADS's q(s'|s,z)).
- `SkillMethod`: the protocol for methods whose target stage is the shared hierarchy (DQN over K
  skills, skills finetuned): HRL (no pre-training), DIAYN and DADS (pre-training on an intrinsic
  reward in tasks sampled uniformly from the family's space).

Modules whose name starts with "_" are not registered as methods (see `methods._discover`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from slidebench.core import EnvInfo, Episode, ParamsChoice, Phase, Transition
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.dqn import DQNConfig
from slidebench.learners.nets import NetworkConfig
from slidebench.learners.sac import SACConfig, SACLearner
from slidebench.methods.hierarchy import SkillHierarchy
from slidebench.methods.schema import Contract, MethodConfig, StageConfig

Batch = dict[str, torch.Tensor]


@dataclass(frozen=True)
class HierarchyConfig(MethodConfig):
    """The sections of a method whose target stage is the shared hierarchy (SLIDE, Uniform, HRL,
    DIAYN, DADS); its own config extends this with K and its objective's learners."""

    sac: SACConfig = field(default_factory=SACConfig)
    """The skill policy pi_l(a|s,z) and its critics, trained by SAC (slidebench/learners/sac.py)."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """pi_h, the target stage's double DQN over the K skills (slidebench/learners/dqn.py)."""


def check_n_skills(k: int) -> int:
    """K must be a positive integer (the same message for every skill method)."""
    if k < 1:
        raise ValueError(f"method.n_skills: got {k}, expected a positive integer")
    return k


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


class NetworkReward:
    """What an `IntrinsicReward` with one learned network shares: the network built under its own
    seed (so a method's other streams stay untouched), its Adam optimiser, one gradient step,
    and checkpoints of both plus the subclass's `extra_state`."""

    def __init__(self, make_net: Callable[[], nn.Module], cfg: NetworkConfig, seed: int) -> None:
        self.device = torch.device(cfg.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.net = make_net()
        self.net.to(self.device)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=cfg.lr, betas=cfg.betas,
                                          eps=cfg.eps, fused=True)

    def minimise(self, loss: torch.Tensor) -> None:
        """One optimiser step on `loss` (built with gradients enabled)."""
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()

    def extra_state(self) -> dict[str, Any]:
        """State beyond the network and optimiser that a checkpoint must hold."""
        return {}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        """Restore what `extra_state` saved."""

    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep copy) of the weights, the optimiser state and the extra state."""
        return copy.deepcopy({"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict(),
                              **self.extra_state()})

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.load_extra_state(state)


class SACTrainer:
    """A SAC learner trained off-policy from its own replay buffer on the stage's schedule.

    Every transition is stored (with its skill index when the learner has skills); from the
    `warmup`-th step on, each step takes `updates_per_step` updates, each on a fresh batch drawn
    with `rng` (shared with the owner, so the owner's RNG stream stays one stream). With a
    `reward`, each batch's rewards are replaced by the intrinsic ones before the update; a table
    collision stays a terminal state for them too (measured, README "What differs from the paper":
    DIAYN's and DADS's mean intrinsic rewards are positive from the start, so ending an episode
    costs them reward and their skills learn to avoid the table; stored as a truncation instead,
    they collided 5-30x more often). `capacity` (default: the stage's) bounds the replay.
    """

    def __init__(self, learner: SACLearner, stage: StageConfig, rng: np.random.Generator,
                 reward: IntrinsicReward | None = None, prefix: str = "skill/",
                 capacity: int | None = None) -> None:
        self.learner, self.stage, self.rng = learner, stage, rng
        self.reward, self.prefix = reward, prefix
        layout = learner.layout
        self.replay = ReplayBuffer(capacity or stage.replay_capacity, layout.flat_dim,
                                   learner.act_dim, {"skill": 1} if learner.n_skills else None)
        self.steps = 0

    def observe(self, t: Transition, skill: int | None) -> dict[str, float]:
        """Store one transition and, past the warmup, update; returns the last update's metrics."""
        extra = {} if skill is None else {"skill": skill}
        self.replay.add(t.obs, t.action, t.reward, t.next_obs, t.terminated, **extra)
        self.steps += 1
        if self.steps < self.stage.warmup:
            return {}
        metrics: dict[str, float] = {}
        for _ in range(self.stage.updates_per_step):
            batch = self.replay.sample(self.learner.cfg.batch_size, self.rng)
            extra_metrics: dict[str, float] = {}
            if self.reward is not None:
                batch["reward"], extra_metrics = self.reward.relabel(batch)
            metrics = {**{f"{self.prefix}{k}": v for k, v in self.learner.update(batch).items()},
                       **extra_metrics}
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """The replay buffer and the step counter (the learner and the RNG belong to the owner)."""
        return {"replay": self.replay.state_dict(), "steps": self.steps}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.replay.load_state_dict(state["replay"])
        self.steps = state["steps"]


def refuse_skills(name: str, state: Mapping[str, Any]) -> None:
    """Methods without a pre-training stage have no artifact to start from."""
    if state:
        raise ValueError(f"pretrained: method {name!r} does not pre-train; it has no skills to load")


class SkillActing:
    """Acting shared by every skill method: in pre-training the episode's skill z drives the skill
    policy; in the target stage the hierarchy picks a skill at every step."""

    skills: SACLearner
    hierarchy: SkillHierarchy
    z: int
    _phase: Phase

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        self._phase = phase
        if phase == "target":
            return self.hierarchy.act(obs, explore)
        return self.skills.act(obs, self.z, deterministic=not explore)

    def current_skill(self) -> int | None:
        return self.hierarchy.choice if self._phase == "target" else self.z


class SkillMethod(SkillActing):
    """The protocol for skill methods whose target stage is the shared `SkillHierarchy`.

    Pre-training (when `pretrains`): each episode draws z ~ p(z) = Uniform(K) and a task
    w ~ Uniform(W) (`begin_episode` returns None), runs pi_l(a|s,z) and trains it with SAC on the
    `objective`'s intrinsic reward. Target stage: pi_h picks z every step; the same SAC learner
    is finetuned on the target reward (`stage.finetune_skills`). Subclasses build the sections and
    the objective; this class holds everything the loop calls.
    """

    pretrains = True
    contract = Contract(metrics=("skill/",), spans_actions=True)
    name = "skill-method"

    def __init__(self, info: EnvInfo, n_skills: int, sac: SACConfig, dqn: DQNConfig,
                 stage: StageConfig, seed: int, objective: IntrinsicReward | None = None) -> None:
        if self.pretrains and objective is None:
            raise ValueError(f"method {self.name!r} pre-trains and needs an intrinsic reward")
        k = check_n_skills(n_skills)
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(3)]
        self.info, self.n_skills, self.stage = info, k, stage
        self.skills = SACLearner(info.layout, info.act_dim, k, sac, seeds[0], info.action_bounds)
        self.hierarchy = SkillHierarchy(info, self.skills, k, dqn, stage, seeds[1])
        self.rng = np.random.default_rng(seeds[2])
        self.objective = objective
        self.pretrainer = (SACTrainer(self.skills, stage, self.rng, objective)
                           if self.pretrains else None)
        self.z = 0
        self._phase: Phase = "pretrain" if self.pretrains else "target"

    @staticmethod
    def objective_seed(seed: int) -> int:
        """The seed a subclass gives its objective's networks (a stream apart from the others)."""
        return int(np.random.SeedSequence(seed).spawn(1)[0].generate_state(1)[0])

    # ----- protocol ---------------------------------------------------------------------------
    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        if phase == "pretrain":
            self.z = int(rng.integers(self.n_skills))
        return None

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        if phase == "target":
            return self.hierarchy.observe(transition)
        if self.pretrainer is None:
            raise RuntimeError(f"method {self.name!r} has no pre-training stage")
        return self.pretrainer.observe(transition, self.z)

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {}

    # ----- checkpoints ------------------------------------------------------------------------
    def skills_state_dict(self) -> dict[str, Any]:
        if not self.pretrains or self.objective is None:
            return {}
        return {"skills": self.skills.state_dict(), "objective": self.objective.state_dict()}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        if not self.pretrains or self.objective is None:
            refuse_skills(self.name, state)
            return
        self.skills.load_state_dict(state["skills"])
        self.objective.load_state_dict(state["objective"])

    def state_dict(self) -> dict[str, Any]:
        state = {"skills": self.skills.state_dict(), "hierarchy": self.hierarchy.state_dict(),
                 "rng": self.rng.bit_generator.state, "z": self.z}
        if self.objective is not None:
            state["objective"] = self.objective.state_dict()
        if self.pretrainer is not None:
            state["pretrain"] = self.pretrainer.state_dict()
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.skills.load_state_dict(state["skills"])
        self.hierarchy.load_state_dict(state["hierarchy"])
        self.rng.bit_generator.state = state["rng"]
        self.z = state["z"]
        if self.objective is not None:
            self.objective.load_state_dict(state["objective"])
        if self.pretrainer is not None:
            self.pretrainer.load_state_dict(state["pretrain"])
