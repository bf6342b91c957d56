"""The shared target stage on its own: pi_h over scripted skills learns what the oracle does, and its
value estimates stay within what the task can pay.

Skill methods differ only in their skills; these tests take the skills' quality out of the picture
(tests/scripted_skills.py: skill i is the oracle restricted to object slot i), so a target stage
that cannot compose good skills (a diverging high-level Q, an exploration schedule that never ends)
fails here whatever the pre-training does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scripted_skills import run_hierarchy

from slidebench.envs.registry import make_env
from slidebench.learners.dqn import DQNConfig
from slidebench.methods.schema import StageConfig

pytestmark = pytest.mark.slow      # three 10k-step target stages (~2 min each)
ORACLE = Path(__file__).resolve().parents[1] / "results" / "oracle.csv"
# One seed's outcome varies by a quarter of the oracle or more: 0.67 / 0.78 / 0.95 of it until
# session 18, 0.38 / 0.72 / 0.87 without the noslip post-solver (session 19). The greedy round at
# 10k is noisy, not the learning: seed 0, evaluated every 5k instead, scored 0.78 / 1.08 / 2.40 /
# 1.81 / 2.54 at 0-20k (0.29 -> 0.93 of the oracle), and seed 3 0.86 -> 2.18.
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def push_a() -> list[tuple[list[tuple[int, float]], list[dict[str, float]]]]:
    """10k target-stage steps on PushEnv-A over the three scripted pushes (greedy evaluation of
    30 episodes before and after), one run per seed."""
    return [run_hierarchy("PushEnv-A", DQNConfig(),
                          StageConfig(replay_capacity=20_000, warmup=500, finetune_skills=False),
                          steps=10_000, eval_every=10_000, eval_episodes=30, seed=seed)
            for seed in SEEDS]


def test_hierarchy_over_scripted_skills_reaches_most_of_the_oracle(push_a) -> None:
    oracle = pd.read_csv(ORACLE).set_index("task").loc["PushEnv-A", "oracle_return"]
    before, after = (np.mean([curve[k][1] for curve, _ in push_a]) for k in (0, 1))
    assert after >= 0.6 * oracle                     # a target stage that learns nothing: ~0.35
    assert after - before >= 0.25 * oracle            # learned, not a lucky initial choice


def test_high_level_q_stays_within_what_the_task_can_pay(push_a) -> None:
    metrics = [m for _, run in push_a for m in run]
    env = make_env("PushEnv-A", seed=0)
    env.reset()
    bound = env.task.return_bound()
    q = np.array([m["dqn/q_mean"] for m in metrics if "dqn/q_mean" in m])
    assert len(q) > 400
    assert np.all(np.abs(q) <= bound)
    assert all(m["dqn/return_bound"] == pytest.approx(bound) for m in metrics if m)
