"""SLIDE (Fang et al., RSS 2021): skills trained in tasks generated per skill, then composed.

Pre-training (Algorithm 1): each episode draws z ~ p(z) (uniform over K), w ~ g(w|z), runs the
skill policy pi_l(a|s,z) in M(w) with SAC updates at every step on the task's own reward. After
the episode, the task discriminator q(z|tau) first scores it (log q(z|tau), before q has trained on
it), then takes a cross-entropy step on a minibatch of recent episodes; the generator takes a step
on J = E[log q(z|tau)] + alpha H(w|z) + E[sum_t gamma^t r_t] (score function for the first and
last terms, analytic entropy) from a minibatch of a short window of the most recent episodes,
each scored when it arrived; alpha takes a step towards H(w|z) = H_bar. q and g update from the
first episode on, at every scale (Algorithm 1 alternates the three updates from the start; only
SAC waits for `stage.warmup` steps, set per scale profile). The target stage is the shared
hierarchy (DQN over skills, skills finetuned).

Why held-out scores: an episode q has trained on scores well above what q would give a new episode
of the same skill (q memorises), so scoring replayed episodes rewards g for nothing. The verdicts
on arrival also give `discriminator/heldout_accuracy`, the diversity the generator really sees
(chance is 1/K).

`generator: uniform` replaces g by uniform sampling over W: the paper's Uniform baseline.
`generator: partition` replaces it by a fixed mode of W per skill (a probe; see
slidebench/learners/partition.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch

from slidebench.core import EnvInfo, Episode, ParamsChoice, Phase
from slidebench.learners.discriminator import DiscriminatorConfig, DiscriminatorLearner
from slidebench.learners.generator import GeneratorConfig, GeneratorLearner
from slidebench.learners.partition import Partition
from slidebench.learners.trajectories import TrajectoryBuffer, discounted_return
from slidebench.methods import register
from slidebench.methods._skills import HierarchyConfig, SkillMethod, Stateful, check_n_skills
from slidebench.methods.schema import configure


@dataclass(frozen=True)
class SlideConfig(HierarchyConfig):
    """SLIDE's settings: its own, then the task generator's and discriminator's sections (the
    skills' `sac`, pi_h's `dqn` and the `stage` schedule come with every skill method's)."""

    n_skills: int = 64
    """K, the number of skills (paper, "Implementation Details": 64 skills)."""
    generator: Literal["learned", "uniform", "partition"] = "learned"
    """"learned": SLIDE's g(w|z); "uniform": w ~ Uniform(W) for every skill (the Uniform
    baseline); "partition": each skill's own fixed mode of W (slidebench/learners/partition.py),
    a probe of the skill learner on tasks that are consistent per skill from the start."""
    partition_bins: int = 4
    """With `generator: partition`, the sub-intervals each continuous parameter's range is cut
    into; our choice: a quarter of each range, so PushEnv's goal cells are 11 cm squares, about
    its largest goal region (tasks/push_env.yaml)."""
    gamma: float = 0.99
    """Discount of the feasibility term sum_t gamma^t r_t; our choice, SAC's discount."""
    episode_buffer: int = 1024
    """Recent episodes kept for discriminator minibatches; our choice (8 batches of 128: q sees
    each episode ~128 times, which is why the generator is scored on held-out verdicts)."""
    generator_window: int = 256
    """The most recent episodes the generator's minibatches are drawn from; our choice: 2 batches,
    so its REINFORCE gradient is near-on-policy (episodes at most 256 generator updates and ~5k
    skill updates old; the importance weight corrects g's change since, nothing corrects the skill
    policy's) while the leave-one-out per-skill baseline still sees ~4 episodes per skill at
    K = 64. A window longer than `episode_buffer` is the whole buffer."""
    pretrain_replay: int = 100_000
    """Transitions the skills' SAC replay keeps in pre-training (at most `stage.replay_capacity`);
    our choice, measured (README, "What differs from the paper"): the goals are not observed, so
    Q(s, a, z) averages the rewards of every task g(w|z) drew while its transitions are in replay;
    100k transitions (5,000 episodes, a fifth of the paper's pre-training) keep that average to
    the generator's recent tasks, where the whole 500k would tie each skill to tasks g has moved
    away from."""
    generator_learner: GeneratorConfig = field(default_factory=GeneratorConfig)
    """The task generator g(w|z) (slidebench/learners/generator.py); its batch_size also sets q's."""
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    """The task discriminator q(z|tau) (slidebench/learners/discriminator.py)."""


@register("slide")
class Slide(SkillMethod):
    """SLIDE as a method adapter (see the module docstring)."""

    pretrains = True
    config: type[SlideConfig] = SlideConfig
    name = "slide"

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        k = check_n_skills(self.cfg.n_skills)
        for key in ("episode_buffer", "generator_window", "pretrain_replay"):
            if getattr(self.cfg, key) < 1:
                raise ValueError(f"method.{key}: got {getattr(self.cfg, key)}, expected a "
                                 "positive integer (episodes kept for q and g)")
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(5)]
        # SAC on the task's own reward, from a replay of the generator's recent tasks
        super().__init__(info, k, self.cfg.sac, self.cfg.dqn, self.cfg.stage,
                         (seeds[0], seeds[3], seeds[4]),
                         pretrain_replay=min(self.cfg.pretrain_replay, self.cfg.stage.replay_capacity))
        self.generator = GeneratorLearner(info.space, k, self.cfg.generator_learner, seeds[1])
        self.discriminator = DiscriminatorLearner(info.layout, info.act_dim, k,
                                                  self.cfg.discriminator, seeds[2])
        self.episodes = TrajectoryBuffer(self.cfg.episode_buffer, info.layout.flat_dim,
                                         info.act_dim, info.horizon)
        self.batch = self.cfg.generator_learner.batch_size
        # the generator's seed: it is not trained when the tasks come from a partition
        self.partition = (Partition(info.space, k, self.cfg.partition_bins, seeds[1])
                          if self.cfg.generator == "partition" else None)

    def task_for(self, z: int) -> ParamsChoice:
        if self.partition is not None:
            return self.partition.task_for(z)
        return None if self.cfg.generator == "uniform" else self.generator.model.as_params_callable(z)

    def pieces(self) -> dict[str, Stateful]:
        pieces: dict[str, Stateful] = {"generator": self.generator,
                                       "discriminator": self.discriminator}
        if self.partition is not None:
            pieces["partition"] = self.partition
        return pieces

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        if phase == "target":
            return {}
        z = torch.tensor([self.z])
        with torch.no_grad():
            behaviour = float(self.generator.model.log_prob(z, [episode.params])[0])
        slot = self.episodes.add(episode.obs, episode.actions, episode.rewards, self.z,
                                 episode.params, behaviour,
                                 discounted_return(episode.rewards, self.cfg.gamma))
        fresh = self.episodes.batch(np.array([slot]))
        log_q, correct = self.discriminator.score(fresh.trajectories, fresh.z)
        self.episodes.set_verdict(slot, float(log_q[0]), bool(correct[0]))
        batch = self.episodes.sample(min(self.batch, len(self.episodes)), self.rng)
        metrics = {f"discriminator/{k}": v for k, v in self.discriminator.update(
            batch.trajectories, batch.z).items()}
        window = self.episodes.batch(self.episodes.recent(self.cfg.generator_window))
        metrics["discriminator/heldout_accuracy"] = float(window.correct.mean())
        metrics["discriminator/heldout_log_q"] = float(window.log_q.mean())
        if self.cfg.generator == "learned":
            rows = self.rng.choice(len(window.z), size=min(self.batch, len(window.z)),
                                   replace=False)
            metrics.update({f"generator/{k}": v for k, v in self.generator.update(
                window.z, window.params, window.log_q, window.discounted_return,
                window.generator_log_prob, torch.from_numpy(rows)).items()})
        return metrics

    # ----- checkpoints: the skeleton's, plus the episodes q and g learn from ------------------
    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "episodes": self.episodes.state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        self.episodes.load_state_dict(state["episodes"])
