"""Pieces shared by the method adapters: config sections, intrinsic rewards, skill methods.

Every method is composed from the same learners (slidebench/learners/), the one update schedule
(methods/offpolicy.py) and, for skill methods, the target stage (methods/hierarchy.py); what
differs is which reward the skills learn from before the target stage. This module holds the parts
that would otherwise be retyped in every adapter:

- `HierarchyConfig`: the learner sections of every method whose target stage is the shared
  hierarchy (the skills' SAC, pi_h's DQN), which each such method's config extends.
- `NetworkReward`: the body of an `IntrinsicReward` with one seeded network and its Adam optimiser,
  checkpointed with them (DIAYN's q(z|s), DADS's q(s'|s,z)).
- `SkillMethod`: the skeleton of methods whose target stage is the shared hierarchy (DQN over K
  skills, skills finetuned): SLIDE and Uniform (pre-training in generated tasks), HRL (no
  pre-training), DIAYN and DADS (pre-training on an intrinsic reward in uniform tasks).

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
from slidebench.learners.dqn import DQNConfig
from slidebench.learners.nets import NetworkConfig
from slidebench.learners.sac import SACConfig, SACLearner
from slidebench.methods.hierarchy import SkillHierarchy
from slidebench.methods.offpolicy import IntrinsicReward, OffPolicyTrainer
from slidebench.methods.schema import Contract, MethodConfig, StageConfig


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


def refuse_skills(name: str, state: Mapping[str, Any]) -> None:
    """Methods without a pre-training stage have no artifact to start from."""
    if state:
        raise ValueError(f"pretrained: method {name!r} does not pre-train; it has no skills to load")


class Stateful(Protocol):
    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...


class SkillMethod:
    """The skeleton of every method whose target stage is the shared `SkillHierarchy` (SLIDE,
    Uniform, HRL, DIAYN, DADS).

    Pre-training (when `pretrains`): each episode draws z ~ p(z) = Uniform(K) and a task from
    `task_for(z)` (default None: w ~ Uniform(W)), runs pi_l(a|s,z) and trains it with SAC on the
    task's reward, or on the `objective`'s intrinsic reward where there is one. Target stage: pi_h
    picks z every step; the same SAC learner is finetuned on the target reward
    (`stage.finetune_skills`). A subclass builds its sections, objective and pieces; `pieces()`
    names what the pre-training artifact holds beside the skills, and this class holds everything
    the loop calls.
    """

    pretrains = True
    contract = Contract(metrics=("skill/",), spans_actions=True)
    name = "skill-method"

    def __init__(self, info: EnvInfo, n_skills: int, sac: SACConfig, dqn: DQNConfig,
                 stage: StageConfig, seeds: tuple[int, int, int],
                 objective: IntrinsicReward | None = None, pretrain_replay: int | None = None
                 ) -> None:
        """`seeds`: the skills', the hierarchy's and the method's own RNG's (`skill_seeds`);
        `pretrain_replay` bounds the pre-training replay (default: the stage's capacity)."""
        k = check_n_skills(n_skills)
        self.info, self.n_skills, self.stage = info, k, stage
        self.skills = SACLearner(info.layout, info.act_dim, k, sac, seeds[0], info.action_bounds)
        self.hierarchy = SkillHierarchy(info, self.skills, k, dqn, stage, seeds[1])
        self.rng = np.random.default_rng(seeds[2])
        self.objective = objective
        self.pretrainer = (OffPolicyTrainer.for_sac(self.skills, stage, self.rng, reward=objective,
                                                    capacity=pretrain_replay)
                           if self.pretrains else None)
        self.z = 0
        self._phase: Phase = "pretrain" if self.pretrains else "target"

    @staticmethod
    def skill_seeds(seed: int) -> tuple[int, int, int]:
        """The three streams `__init__` takes, from a run's seed."""
        a, b, c = (int(s) for s in np.random.SeedSequence(seed).generate_state(3))
        return a, b, c

    @staticmethod
    def objective_seed(seed: int) -> int:
        """The seed a subclass gives its objective's networks (a stream apart from the others)."""
        return int(np.random.SeedSequence(seed).spawn(1)[0].generate_state(1)[0])

    def task_for(self, z: int) -> ParamsChoice:
        """The task of a pre-training episode of skill z (None: uniform over the family)."""
        return None

    def pieces(self) -> dict[str, Stateful]:
        """What the pre-training artifact holds beside the skills, by name."""
        return {} if self.objective is None else {"objective": self.objective}

    # ----- protocol ---------------------------------------------------------------------------
    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        if phase == "target":
            return None
        self.z = int(rng.integers(self.n_skills))
        return self.task_for(self.z)

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        self._phase = phase
        if phase == "target":
            return self.hierarchy.act(obs, explore)
        if explore and self.pretrainer is not None and self.pretrainer.acts_randomly:
            return self.skills.random_action(self.rng)
        return self.skills.act(obs, self.z, deterministic=not explore)

    def current_skill(self) -> int | None:
        return self.hierarchy.choice if self._phase == "target" else self.z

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
        if not self.pretrains:
            return {}
        return {"skills": self.skills.state_dict(),
                **{key: piece.state_dict() for key, piece in self.pieces().items()}}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        if not self.pretrains:
            refuse_skills(self.name, state)
            return
        self.skills.load_state_dict(state["skills"])
        for key, piece in self.pieces().items():
            piece.load_state_dict(state[key])

    def state_dict(self) -> dict[str, Any]:
        state = {"skills": self.skills.state_dict(), "hierarchy": self.hierarchy.state_dict(),
                 "rng": self.rng.bit_generator.state, "z": self.z,
                 **{key: piece.state_dict() for key, piece in self.pieces().items()}}
        if self.pretrainer is not None:
            state["pretrain"] = self.pretrainer.state_dict()
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.skills.load_state_dict(state["skills"])
        self.hierarchy.load_state_dict(state["hierarchy"])
        self.rng.bit_generator.state = state["rng"]
        self.z = state["z"]
        for key, piece in self.pieces().items():
            piece.load_state_dict(state[key])
        if self.pretrainer is not None:
            self.pretrainer.load_state_dict(state["pretrain"])
