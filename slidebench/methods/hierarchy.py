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
from slidebench.methods.offpolicy import OffPolicyTrainer
from slidebench.methods.schema import StageConfig


class SkillHierarchy:
    """pi_h (double DQN over skill indices) on top of a skill-conditioned SAC policy; pi_h and
    the finetuned skills each train on their own replay, on the stage's schedule."""

    def __init__(self, info: EnvInfo, skills: SACLearner, n_skills: int, dqn: DQNConfig,
                 stage: StageConfig, seed: int) -> None:
        self.skills, self.n_skills, self.stage = skills, n_skills, stage
        self.return_bound = info.return_bound
        self.high = DQNLearner(info.layout, n_skills, dqn, seed, stage_steps=info.target_iters,
                               value_bound=info.return_bound)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed).generate_state(1)[0])
        obs_dim = info.layout.flat_dim
        high_replay = ReplayBuffer(stage.replay_capacity, obs_dim, 1)   # action = z
        skill_replay = ReplayBuffer(stage.replay_capacity, obs_dim, info.act_dim, {"skill": 1})
        self.high_trainer = OffPolicyTrainer(self.high, high_replay, stage, self.rng, "dqn/")
        self.skill_trainer = OffPolicyTrainer(skills, skill_replay, stage, self.rng, "skill/")
        self.choice = 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        # epsilon=None follows pi_h's exploration schedule; evaluation is greedy.
        self.choice = self.high.act(obs, None if explore else 0.0, self.rng)
        return self.skills.act(obs, self.choice, deterministic=not explore)

    def observe(self, t: Transition) -> dict[str, float]:
        self.high_trainer.store(t.obs, np.array([self.choice], np.float32), t.reward, t.next_obs,
                                self.high_trainer.ends(t))
        finetune = self.stage.finetune_skills
        if finetune:
            self.skill_trainer.store(t.obs, t.action, t.reward, t.next_obs,
                                     self.skill_trainer.ends(t), skill=self.choice)
        metrics: dict[str, float] = {}
        if not self.high_trainer.ready:
            return metrics
        for _ in range(self.stage.updates_per_step):
            metrics.update(self.high_trainer.update_once())
            metrics["dqn/return_bound"] = self.return_bound
            if finetune:
                metrics.update(self.skill_trainer.update_once())
        return metrics

    def state_dict(self) -> dict[str, Any]:
        return {"high": self.high.state_dict(), "high_trainer": self.high_trainer.state_dict(),
                "skill_trainer": self.skill_trainer.state_dict(), "choice": self.choice,
                "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.high.load_state_dict(state["high"])
        self.high_trainer.load_state_dict(state["high_trainer"])
        self.skill_trainer.load_state_dict(state["skill_trainer"])
        self.choice = state["choice"]
        self.rng.bit_generator.state = state["rng"]
