"""`slidebench.figures.behaviour`: what a target run's greedy policy did in an evaluation round.

On the recordings of tiny SLIDE and SAC target runs, and on copies of their episodes whose objects
and fingertip are moved by hand, so that each number has a known answer.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from slidebench.figures import behaviour, spotcheck
from slidebench.record import read_episodes
from slidebench.run import run

BUDGET = ["budget.pretrain_iters=60", "budget.target_iters=60", "budget.eval_every=20",
          "budget.eval_episodes=3", "budget.checkpoint_every=20"]
TINY = {"slide": [*BUDGET, "method.stage.warmup=20", "method.n_skills=4", "method.episode_buffer=16",
                  "method.generator_learner.batch_size=8", "method.sac.batch_size=16",
                  "method.dqn.batch_size=16"],
        "sac": [*BUDGET, "method.stage.warmup=20", "method.sac.batch_size=16"]}


@pytest.fixture(scope="module")
def spot(tmp_path_factory) -> Path:
    """A spot-check folder holding complete tiny SLIDE and SAC target runs on PushEnv-A (composed
    here: conftest's run_config is function-scoped)."""
    folder = tmp_path_factory.mktemp("paper") / "spotcheck"
    for method in ("slide", "sac"):
        path = folder / method / "PushEnv-A" / "default" / "seed0"
        with initialize_config_module("slidebench.conf", version_base=None):
            cfg = compose("run", overrides=["progress=false", f"method={method}", "task=PushEnv-A",
                                            f"run_dir={path}", *TINY[method]])
        run(OmegaConf.to_container(cfg, resolve=True))
    return folder


def test_the_last_round_is_read_with_its_skills(spot: Path) -> None:
    slide = behaviour.of_run(spot / "slide" / "PushEnv-A" / "default" / "seed0")
    sac = behaviour.of_run(spot / "sac" / "PushEnv-A" / "default" / "seed0")
    assert slide is not None and sac is not None
    assert slide.iteration == sac.iteration == 60 and slide.episodes == sac.episodes == 3
    assert 1 <= (slide.skills_used or 0) <= 4 and 0.25 <= (slide.top_skill_share or 0) <= 1
    assert sac.skills_used is None and sac.top_skill_share is None   # no skills to choose
    assert 0.0 < slide.object_height < 0.05 and 0.0 < slide.lowest_tip < 0.3
    assert behaviour.of_run(spot) is None                             # no recordings there


def test_each_number_follows_the_episodes(spot: Path) -> None:
    episodes = read_episodes(behaviour.last_round(spot / "sac" / "PushEnv-A" / "default" / "seed0"))
    still = []
    for e in episodes:       # every object where it started, the fingertip at 7 cm
        objects = np.repeat(e.obs["objects"][:1], len(e.obs["objects"]), axis=0)
        gripper = e.obs["gripper"].copy()
        gripper[:, 2] = 0.07
        still.append(replace(e, obs={**e.obs, "objects": objects, "gripper": gripper}))
    quiet = behaviour.summarise(still)
    assert quiet.moved_share == 0.0 and quiet.lowest_tip == pytest.approx(0.07)
    pushed = still[0].obs["objects"].copy()
    present = int(np.flatnonzero(still[0].obs["object_mask"][0] > 0)[0])
    pushed[-1, present, 0] += 2 * behaviour.MOVED
    nudged = still[1].obs["objects"].copy()
    nudged[-1, present, 1] += behaviour.MOVED / 2             # below the threshold
    skills = np.array([2] * (still[0].steps - 1) + [1])
    mixed = [replace(still[0], obs={**still[0].obs, "objects": pushed}, skills=skills),
             replace(still[1], obs={**still[1].obs, "objects": nudged}, skills=np.full(still[1].steps, 2))]
    found = behaviour.summarise(mixed)
    assert found.moved_share == 0.5
    assert found.skills_used == 2
    assert found.top_skill_share == pytest.approx((2 * still[0].steps - 1) / (2 * still[0].steps))
    with pytest.raises(ValueError, match="no episodes"):
        behaviour.summarise([])


def test_the_spot_check_section_shows_complete_runs_behaviour_and_learners(spot: Path) -> None:
    text = spotcheck.section(spot, {"PushEnv-A": 2.0})
    assert "greedy policy does in its last evaluation round" in text
    rows = {line.split(" | ")[0][2:]: line for line in text.splitlines()
            if line.startswith(("| slide | PushEnv-A | 60 |", "| sac | PushEnv-A | 60 |"))}
    assert rows["sac"].endswith("| – |") and rows["slide"].endswith("on one) |")
    assert "| critic loss, median bin | peak | last bin | α |" in text
    learners = {line.split(" | ")[0][2:]: line.split(" | ")[2] for line in text.splitlines()
                if line.startswith(("| slide | PushEnv-A | skill |", "| sac | PushEnv-A | sac |"))}
    assert learners == {"slide": "skill", "sac": "sac"}
    assert any(line.startswith("| slide | PushEnv-A | dqn |") and line.endswith("| – |")
               for line in text.splitlines())
