"""The target stage shared by every skill method: a DQN high-level policy over K skills.

Paper ("Background"): pi_h(z|s) picks a skill index at every step, trained with Q-learning on the
target task's reward, while the skill policies pi_l(a|s,z) are finetuned on the same reward.
Each update logs `dqn/q_mean` beside `dqn/return_bound`, the most the target task can pay
(`EnvInfo.return_bound`): a high-level Q above it has diverged. tests/test_hierarchy.py runs this
stage over scripted skills, apart from the quality of learned ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from slidebench.core import EnvInfo, Transition
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.dqn import DQNConfig, DQNLearner
from slidebench.learners.sac import SACLearner
from slidebench.methods.schema import StageConfig


class SkillHierarchy:
    """pi_h (double DQN over skill indices) on top of a skill-conditioned SAC policy."""

    def __init__(self, info: EnvInfo, skills: SACLearner, n_skills: int, dqn: DQNConfig,
                 stage: StageConfig, seed: int) -> None:
        self.skills, self.n_skills, self.stage = skills, n_skills, stage
        self.return_bound = info.return_bound
        self.batch_size = dqn.batch_size
        self.high = DQNLearner(info.layout, n_skills, dqn, seed, stage_steps=info.target_iters)
        obs_dim = info.layout.flat_dim
        self.high_replay = ReplayBuffer(stage.replay_capacity, obs_dim, 1)   # action = z
        self.skill_replay = ReplayBuffer(stage.replay_capacity, obs_dim, info.act_dim,
                                         {"skill": 1})
        self.rng = np.random.default_rng(np.random.SeedSequence(seed).generate_state(1)[0])
        self.steps = 0
        self.choice = 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        # epsilon=None follows pi_h's exploration schedule; evaluation is greedy.
        self.choice = self.high.act(obs, None if explore else 0.0, self.rng)
        return self.skills.act(obs, self.choice, deterministic=not explore)

    def observe(self, t: Transition) -> dict[str, float]:
        self.steps += 1
        self.high_replay.add(t.obs, np.array([self.choice], np.float32), t.reward, t.next_obs,
                             t.terminated)
        if self.stage.finetune_skills:
            self.skill_replay.add(t.obs, t.action, t.reward, t.next_obs, t.terminated,
                                  skill=self.choice)
        metrics: dict[str, float] = {}
        if self.steps < self.stage.warmup:
            return metrics
        for _ in range(self.stage.updates_per_step):
            metrics.update({f"dqn/{k}": v for k, v in self.high.update(
                self.high_replay.sample(self.batch_size, self.rng)).items()})
            metrics["dqn/return_bound"] = self.return_bound
            if self.stage.finetune_skills:
                metrics.update({f"skill/{k}": v for k, v in self.skills.update(
                    self.skill_replay.sample(self.skills.cfg.batch_size, self.rng)).items()})
        return metrics

    def state_dict(self) -> dict[str, Any]:
        return {"high": self.high.state_dict(), "high_replay": self.high_replay.state_dict(),
                "skill_replay": self.skill_replay.state_dict(), "steps": self.steps,
                "choice": self.choice, "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.high.load_state_dict(state["high"])
        self.high_replay.load_state_dict(state["high_replay"])
        self.skill_replay.load_state_dict(state["skill_replay"])
        self.steps, self.choice = state["steps"], state["choice"]
        self.rng.bit_generator.state = state["rng"]
