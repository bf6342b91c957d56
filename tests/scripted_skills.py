"""Scripted skills for testing the target stage apart from learned skills: skill i is the family's
oracle restricted to object slot i (it pushes or carries that object, then waits above the table).

A `SkillHierarchy` built on them should learn, from the target reward alone, which object to work
on next; `run_hierarchy` runs that target stage on one environment with the test's own loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import dm_env
import numpy as np

from slidebench.core import Transition
from slidebench.envs.registry import make_env
from slidebench.envs.tabletop import N_SLOTS, TabletopEnvironment
from slidebench.learners.dqn import DQNConfig
from slidebench.loop import env_info
from slidebench.methods.hierarchy import SkillHierarchy
from slidebench.methods.schema import StageConfig


class ScriptedSkills:
    """N_SLOTS oracles, one per object slot, all stepped on every timestep so that each keeps its
    own phase; `act(obs, z)` returns skill z's action for the latest timestep."""

    n_skills = N_SLOTS

    def __init__(self, env: TabletopEnvironment) -> None:
        self.oracles = [self._restricted(env, slot) for slot in range(N_SLOTS)]
        self.actions: list[np.ndarray] = []

    @staticmethod
    def _restricted(env: TabletopEnvironment, slot: int) -> Callable[[dm_env.TimeStep], Any]:
        oracle = env.task.make_oracle()
        pending = oracle._pending
        oracle._pending = lambda obs: [i for i in pending(obs) if i == slot]
        return oracle

    def see(self, timestep: dm_env.TimeStep) -> None:
        self.actions = [np.asarray(o(timestep), np.float32) for o in self.oracles]

    def act(self, obs: np.ndarray, z: int, deterministic: bool = True) -> np.ndarray:
        return self.actions[z]


def run_hierarchy(task: str, dqn: DQNConfig, stage: StageConfig, steps: int,
                  eval_every: int, eval_episodes: int, seed: int = 0
                  ) -> tuple[list[tuple[int, float]], list[dict[str, float]]]:
    """Train pi_h over scripted skills for `steps` steps; returns the greedy evaluation curve
    [(step, mean return)] every `eval_every` steps and at the end, and the training metrics of each
    episode's last update."""
    env, eval_env = make_env(task, seed=seed), make_env(task, seed=seed + 1)
    info = env_info(env, target_iters=steps)
    skills, eval_skills = ScriptedSkills(env), ScriptedSkills(eval_env)
    hierarchy = SkillHierarchy(info, skills, N_SLOTS, dqn, stage, seed)   # type: ignore[arg-type]
    layout = info.layout
    curve: list[tuple[int, float]] = []
    metrics: list[dict[str, float]] = []

    def evaluate(step: int) -> None:
        hierarchy.skills = eval_skills                                    # type: ignore[assignment]
        returns = []
        for _ in range(eval_episodes):
            timestep, total = eval_env.reset(), 0.0
            while not timestep.last():
                eval_skills.see(timestep)
                timestep = eval_env.step(hierarchy.act(layout.flatten(timestep.observation),
                                                       explore=False))
                total += float(timestep.reward)
            returns.append(total)
        curve.append((step, float(np.mean(returns))))
        hierarchy.skills = skills                                         # type: ignore[assignment]

    done = 0
    while done < steps:
        if done >= len(curve) * eval_every:
            evaluate(done)
        timestep = env.reset()
        last: dict[str, float] = {}
        while not timestep.last():
            skills.see(timestep)
            obs = layout.flatten(timestep.observation)
            action = hierarchy.act(obs, explore=True)
            timestep = env.step(action)
            last = hierarchy.observe(Transition(obs, action, float(timestep.reward),
                                                layout.flatten(timestep.observation),
                                                terminated=timestep.discount == 0.0)) or last
            done += 1
        metrics.append(last)
    evaluate(done)
    return curve, metrics
