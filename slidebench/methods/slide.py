"""SLIDE (Fang et al., RSS 2021): skills trained in tasks generated per skill, then composed.

Pre-training (Algorithm 1): each episode draws z ~ p(z) (uniform over K), w ~ g(w|z), runs the
skill policy pi_l(a|s,z) in M(w) with SAC updates at every step on the task's own reward; after
the episode the task discriminator q(z|tau) takes a cross-entropy step and the generator a step on
J = E[log q(z|tau)] + alpha H(w|z) + E[sum_t gamma^t r_t] (score function for the first and last
terms, analytic entropy), and alpha a step towards H(w|z) = H_bar. The target stage is the shared
hierarchy (DQN over skills, skills finetuned).

`generator: uniform` replaces g by uniform sampling over W: the paper's Uniform baseline.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

from slidebench.discriminator import DiscriminatorConfig, DiscriminatorLearner
from slidebench.dqn import DQNConfig
from slidebench.generator import GeneratorConfig, GeneratorLearner
from slidebench.hierarchy import SkillHierarchy, StageConfig
from slidebench.methods import register
from slidebench.methods._skills import SACTrainer, SkillActing, build_sections, check_n_skills
from slidebench.methods.protocol import EnvInfo, Episode, ParamsChoice, Phase, Transition
from slidebench.sac import SACConfig, SACLearner
from slidebench.trajectories import TrajectoryBuffer, discounted_return


@dataclass
class SlideConfig:
    """SLIDE's own settings; the learners' settings are their own config sections."""

    n_skills: int = 64
    """K, the number of skills (paper, "Implementation Details": 64 skills)."""
    generator: Literal["learned", "uniform"] = "learned"
    """"learned": SLIDE's g(w|z); "uniform": w ~ Uniform(W) for every skill (the Uniform baseline)."""
    gamma: float = 0.99
    """Discount of the feasibility term sum_t gamma^t r_t; our choice, SAC's discount."""
    episode_buffer: int = 1024
    """Recent episodes kept for discriminator and generator minibatches; our choice (8 batches)."""


@register("slide")
class Slide(SkillActing):
    """SLIDE as a method adapter (see the module docstring)."""

    pretrains = True

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg, sections = build_sections(cfg, SlideConfig, {
            "sac": SACConfig, "dqn": DQNConfig, "generator_learner": GeneratorConfig,
            "discriminator": DiscriminatorConfig, "stage": StageConfig}, device)
        self.stage: StageConfig = sections["stage"]
        k = check_n_skills(self.cfg.n_skills)
        if self.cfg.episode_buffer < 1:
            raise ValueError(f"method.episode_buffer: got {self.cfg.episode_buffer}, expected a "
                             "positive integer (episodes kept for q and g)")
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(5)]
        self.info = info
        self.skills = SACLearner(info.layout, info.act_dim, k, sections["sac"], seeds[0],
                                 info.action_bounds)
        self.generator = GeneratorLearner(info.space, k, sections["generator_learner"], seeds[1])
        self.discriminator = DiscriminatorLearner(info.layout, info.act_dim, k,
                                                  sections["discriminator"], seeds[2])
        self.episodes = TrajectoryBuffer(self.cfg.episode_buffer, info.layout.flat_dim,
                                         info.act_dim, info.horizon)
        self.hierarchy = SkillHierarchy(info, self.skills, k, sections["dqn"], self.stage, seeds[3])
        self.rng = np.random.default_rng(seeds[4])
        self.pretrainer = SACTrainer(self.skills, self.stage, self.rng)   # SAC on the task reward
        self.batch = sections["generator_learner"].batch_size
        self.z = 0
        self._phase: Phase = "pretrain"

    # ----- protocol ---------------------------------------------------------------------------
    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        if phase == "target":
            return None
        self.z = int(rng.integers(self.cfg.n_skills))
        if self.cfg.generator == "uniform":
            return None
        return self.generator.generator.as_params_callable(self.z)

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        if phase == "target":
            return self.hierarchy.observe(transition)
        return self.pretrainer.observe(transition, self.z)

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        if phase == "target":
            return {}
        z = torch.tensor([self.z])
        with torch.no_grad():
            behaviour = float(self.generator.generator.log_prob(z, [episode.params])[0])
        self.episodes.add(episode.obs, episode.actions, episode.rewards, self.z, episode.params,
                          behaviour, discounted_return(episode.rewards, self.cfg.gamma))
        batch = self.episodes.sample(min(self.batch, len(self.episodes)), self.rng)
        # Algorithm 1: score the batch with q before q's own update, then step g on that score.
        log_q, disc_metrics = self.discriminator.score_and_update(batch.trajectories, batch.z)
        metrics = {f"discriminator/{k}": v for k, v in disc_metrics.items()}
        if self.cfg.generator == "learned":
            metrics.update({f"generator/{k}": v for k, v in self.generator.update(
                batch.z, batch.params, log_q, batch.discounted_return,
                batch.generator_log_prob).items()})
        return metrics

    # ----- checkpoints ------------------------------------------------------------------------
    def skills_state_dict(self) -> dict[str, Any]:
        return {"skills": self.skills.state_dict(), "generator": self.generator.state_dict(),
                "discriminator": self.discriminator.state_dict()}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        self.skills.load_state_dict(state["skills"])
        self.generator.load_state_dict(state["generator"])
        self.discriminator.load_state_dict(state["discriminator"])

    def state_dict(self) -> dict[str, Any]:
        return {**self.skills_state_dict(), **self.pretrainer.state_dict(),   # replay, steps
                "episodes": self.episodes.state_dict(), "hierarchy": self.hierarchy.state_dict(),
                "rng": self.rng.bit_generator.state, "z": self.z}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.load_skills(state)
        self.pretrainer.load_state_dict(state)
        self.episodes.load_state_dict(state["episodes"])
        self.hierarchy.load_state_dict(state["hierarchy"])
        self.rng.bit_generator.state = state["rng"]
        self.z = state["z"]


