"""`python -m slidebench.figures skills`: each pre-trained skill alone on a target task.

On a tiny SLIDE pre-training run (4 skills): the command writes its figure and one cached row per
skill, measures what the skills do (a skill driven to the table's floor and one held at the top of
the workspace are told apart), reuses its cache only when asked and when it matches, refuses bad
inputs before any rollout, and REPORT.md's spot-check section reads the cache.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf
from pretraining_runs import tiny_run

from slidebench.envs.tabletop import WORKSPACE_FLOOR_Z
from slidebench.figures import __main__ as cli
from slidebench.figures import skills, spotcheck
from slidebench.learners.sac import SACLearner


@pytest.fixture(scope="module")
def slide_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny SLIDE pre-training for the module (each test's rollouts write its cache anew)."""
    def make(*overrides: str) -> dict:
        with initialize_config_module("slidebench.conf", version_base=None):
            cfg = compose("run", overrides=["progress=false", *overrides])
        return OmegaConf.to_container(cfg, resolve=True)

    return tiny_run(make, tmp_path_factory.mktemp("skills") / "slide", "slide")


def _hold(z: float) -> Any:
    """A skill policy that sends the fingertip to the workspace's centre at height action z."""
    return lambda self, obs, skill, deterministic, rng=None: np.array([0.0, 0.0, z], np.float32)


def test_the_command_draws_and_caches_one_row_per_skill(slide_run: Path, tmp_path: Path) -> None:
    assert cli.main(["skills", str(slide_run), "--episodes", "2", "--out", str(tmp_path)]) == 0
    for suffix in ("png", "pdf"):
        assert (tmp_path / f"skills-PushEnv-A.{suffix}").stat().st_size > 0
    table = pd.read_csv(skills.cache_path(slide_run, "PushEnv-A"))
    assert list(table.columns) == list(skills.COLUMNS)
    assert table["skill"].tolist() == [0, 1, 2, 3]
    assert (table["episodes"] == 2).all() and (table["target"] == "PushEnv-A").all()
    assert table["moved_share"].between(0.0, 1.0).all()
    assert table["lowest_tip"].between(0.0, 0.2).all()


def test_the_rollout_tells_a_skill_on_the_floor_from_one_held_up(
        slide_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(SACLearner, "act", _hold(-1.0))
    down = skills.rollout(slide_run, "PushEnv-A", episodes=2)
    monkeypatch.setattr(SACLearner, "act", _hold(1.0))
    up = skills.rollout(slide_run, "PushEnv-A", episodes=2)
    assert (down["lowest_tip"] < WORKSPACE_FLOOR_Z + 0.005).all()
    assert (up["lowest_tip"] > 0.05).all()
    # the same initial states for every skill: identical policies, identical rows
    assert down["mean_return"].nunique() == 1 and up["mean_return"].nunique() == 1


def test_if_stale_reuses_only_a_matching_cache(slide_run: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    assert cli.main(["skills", str(slide_run), "--episodes", "2", "--out", str(tmp_path)]) == 0
    calls = []
    real = skills.rollout
    monkeypatch.setattr(skills, "rollout", lambda *a, **k: calls.append(a) or real(*a, **k))
    assert cli.main(["skills", str(slide_run), "--episodes", "2", "--out", str(tmp_path),
                     "--if-stale"]) == 0
    assert calls == []
    assert cli.main(["skills", str(slide_run), "--episodes", "1", "--out", str(tmp_path),
                     "--if-stale"]) == 0
    assert len(calls) == 1
    assert (pd.read_csv(skills.cache_path(slide_run, "PushEnv-A"))["episodes"] == 1).all()


@pytest.mark.parametrize(("args", "message"), [
    (["--target", "TidyEnv-A"], "--target must be one of PushEnv's targets"),
    (["--episodes", "0"], "--episodes: got 0"),
])
def test_bad_inputs_get_one_error_before_any_rollout(
        slide_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str], args: list[str], message: str) -> None:
    monkeypatch.setattr(skills, "rollout", lambda *a, **k: pytest.fail("rolled out"))
    assert cli.main(["skills", str(slide_run), *args, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_a_run_without_skills_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["skills", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "needs config.yaml and skills.pt" in capsys.readouterr().err


def test_the_report_reads_the_cache(slide_run: Path, tmp_path: Path) -> None:
    assert cli.main(["skills", str(slide_run), "--episodes", "1", "--out", str(tmp_path)]) == 0
    table = pd.read_csv(skills.cache_path(slide_run, "PushEnv-A"))
    lines = spotcheck.skill_lines(slide_run, {"PushEnv-A": 2.0})
    assert len(lines) == 1
    best = table["mean_return"].max()
    assert f"best skill {best:.3f}" in lines[0] and "of the oracle's 2.00" in lines[0]
    assert f"of {len(table)} skills moved an object" in lines[0]
