"""`python -m slidebench.figures pretraining`: the figure and summary of a pre-training run.

On tiny SLIDE and Uniform pre-training runs made by `slidebench.run.run`, and on hand-made run
directories: a generator whose logits favour one category per skill, and inputs that are not a
generator's pre-training run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from pretraining_runs import drawn, tiny_run

from slidebench.envs.spec import task_space
from slidebench.figures import __main__ as cli
from slidebench.figures import pretraining, spotcheck
from slidebench.learners.generator import TaskGenerator, max_entropy

SPACE = task_space("PushEnv")


def check_uniform_reference(summary: dict[str, Any]) -> None:
    """The summary's uniform values are Uniform(W)'s: 1/n, range / sqrt(12), the family max."""
    assert summary["max_entropy"] == pytest.approx(max_entropy(SPACE))
    for p in SPACE.parameters:
        entry = summary["parameters"][p.name]
        if p.kind == "categorical":
            assert entry["uniform_max_p"] == pytest.approx(1 / len(p.choices))
        else:
            assert entry["uniform_std"] == pytest.approx((p.high - p.low) / math.sqrt(12))
            assert entry["uniform_mean"] == pytest.approx((p.low + p.high) / 2)
    assert summary["concentration"]["object categories"]["uniform_max_p"] == pytest.approx(
        np.mean([1 / 3, 1 / 4, 1 / 4]))
    assert summary["concentration"]["goal locations"]["uniform_std_fraction"] == pytest.approx(
        1 / math.sqrt(12))


def test_a_slide_run_gets_its_figure_and_a_consistent_summary(tmp_path: Path, run_config) -> None:
    path = tiny_run(run_config, tmp_path / "slide", "slide")
    summary = drawn(path)
    check_uniform_reference(summary)
    assert summary["n_skills"] == len(summary["skills"]) == 4
    assert "skills.pt" in summary["source"]
    for skill in summary["skills"]:
        assert 0 <= skill["entropy"] <= summary["max_entropy"] + 1e-4   # 200 iterations: near max
        for name, max_p in skill["max_p"].items():
            assert 1 / len(SPACE[name].choices) - 1e-6 <= max_p <= 1
    # the generator read back is the one the run logged: its mean H(w|z) one step on
    rows = [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]
    assert summary["entropy"]["mean"] == pytest.approx(rows[-1]["generator/entropy"], abs=1e-2)
    # the share of episodes that earned any reward, over the first and the last 10% of them
    paid = [abs(r["return"]) > pretraining.REWARDED for r in rows if r["phase"] == "pretrain"]
    k = max(1, len(paid) // 10)
    assert summary["rewarded_share"] == {"first": pytest.approx(np.mean(paid[:k])),
                                         "last": pytest.approx(np.mean(paid[-k:]))}
    # the end-of-run numbers are means over the last tenth of the iterations
    pre = [r for r in rows if r["phase"] == "pretrain"]
    width = math.ceil(pre[-1]["iteration"] * pretraining.TAIL_FRACTION)
    tail = [r["return"] for r in pre if r["iteration"] > pre[-1]["iteration"] - width]
    assert tail and summary["tail"]["return"] == pytest.approx(np.mean(tail))
    lines = "\n".join(spotcheck.pretraining_lines(summary, "PushEnv"))
    assert f"generator H(w|z): mean {summary['tail']['generator/entropy']:.2f} nats" in lines

    dists, _ = pretraining.load_generator(pretraining.read_run(path))
    for probs in dists.probs.values():
        np.testing.assert_allclose(probs.sum(1), 1, atol=1e-5)

    (path / "skills.pt").unlink()       # a run without skills.pt reads its checkpoint instead
    fallback = drawn(path, "--out", str(tmp_path / "fallback"))
    assert "checkpoint.pt" in fallback["source"] and "200" in fallback["source"]
    assert fallback["skills"] == summary["skills"]     # g is not trained after pre-training


def test_a_uniform_run_shows_the_uniform_for_every_skill(tmp_path: Path, run_config) -> None:
    summary = drawn(tiny_run(run_config, tmp_path / "uniform", "uniform"))
    check_uniform_reference(summary)
    assert summary["generator"] == "uniform"
    # REPORT.md's spot-check lines: no generator to report, the rewarded share as for SLIDE
    lines = "\n".join(spotcheck.pretraining_lines(summary, "PushEnv"))
    assert "no generator: every skill's tasks from Uniform(W), H(w|z) at the family maximum 12.19" \
        in lines
    assert f"{summary['rewarded_share']['last']:.1%} of the last 10%" in lines
    for skill in summary["skills"]:
        assert skill["entropy"] == pytest.approx(max_entropy(SPACE))
        for name, max_p in skill["max_p"].items():
            assert max_p == pytest.approx(1 / len(SPACE[name].choices))
        for name, std in skill["std"].items():
            assert std == pytest.approx(summary["parameters"][name]["uniform_std"])


def write_run_dir(path: Path, state: dict[str, torch.Tensor], n_skills: int) -> Path:
    """A hand-made SLIDE run directory: its config, two metric rows and skills.pt."""
    path.mkdir()
    config = {"task": "PushEnv-A", "budget": {"pretrain_iters": 40},
              "method": {"name": "slide", "n_skills": n_skills, "generator": "learned",
                         "generator_learner": {"hidden": 64, "target_entropy": 3.0}}}
    (path / "config.yaml").write_text(yaml.safe_dump(config))
    rows = [{"phase": "pretrain", "iteration": i, "return": 0.5, "generator/entropy": 1.0,
             "generator/entropy_min": 0.5, "generator/entropy_max": 1.5} for i in (20, 40)]
    (path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    torch.save({"generator": {"generator": state}}, path / "skills.pt")
    return path


def test_logits_favouring_one_category_per_skill_give_max_p_near_one(tmp_path: Path) -> None:
    """Skill z's network passes its one-hot through to a logit of 20 on choice z mod n of every
    categorical parameter: the summary must see each skill concentrated on that choice."""
    n_skills = 4
    generator = TaskGenerator(SPACE, n_skills)
    layout = generator.layout
    with torch.no_grad():
        for layer in (generator.net[0], generator.net[2]):
            layer.weight.zero_()
            layer.bias.zero_()
            layer.weight[:n_skills, :n_skills] = torch.eye(n_skills)
        offset = 0
        for p in layout.categorical:
            for z in range(n_skills):
                generator.net[4].weight[offset + z % len(p.choices), z] = 20.0
            offset += len(p.choices)
    summary = drawn(write_run_dir(tmp_path / "run", generator.state_dict(), n_skills))
    for skill in summary["skills"]:
        for name, max_p in skill["max_p"].items():
            assert max_p > 0.999
            assert skill["argmax"][name] == SPACE[name].choices[skill["z"] % len(SPACE[name].choices)]
    categories = summary["concentration"]["object categories"]
    assert categories["mean_max_p"] > 0.999 and categories["share_max_p_at_least_0.9"] == 1.0
    goals = summary["concentration"]["goal locations"]   # continuous heads as initialised:
    assert goals["mean_std_fraction"] == pytest.approx(1 / math.sqrt(12), abs=0.01)  # near uniform
    assert goals["share_std_at_most_0.5_uniform"] == 0.0


def test_metrics_drop_a_cut_off_last_line_and_bin_by_one_percent(tmp_path: Path) -> None:
    rows = [{"phase": "pretrain", "iteration": 20 * (i + 1), "return": float(i),
             **({"skill/alpha": 0.1} if i >= 100 else {})} for i in range(200)]
    rows.append({"phase": "target", "iteration": 20, "return": 99.0})
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"phase": "pretr')
    frame = pretraining.read_metrics(path)
    assert len(frame) == 200 and set(frame["phase"]) == {"pretrain"}
    trend = pretraining.binned(frame)                 # 4000 iterations: bins of 40, two rows each
    assert len(trend) == 100 and trend["return"].iloc[1] == pytest.approx(2.5)
    assert trend["return"].iloc[-1] == pytest.approx(198.5)   # the last episode is no bin of its own
    tail = pretraining.binned(frame, pretraining.TAIL_FRACTION)   # the summary's end: 20 rows
    assert len(tail) == 10 and tail["return"].iloc[-1] == pytest.approx(189.5)
    assert trend["rewarded"].iloc[0] == 0.5 and (trend["rewarded"].iloc[1:] == 1).all()
    assert trend["skill/alpha"].isna().sum() == 50      # NaN only where nothing was logged


def test_a_run_dir_without_metrics_or_without_a_generator_is_one_line_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    sac = tmp_path / "sac"
    sac.mkdir()
    (sac / "config.yaml").write_text(yaml.safe_dump({"task": "PushEnv-A",
                                                     "method": {"name": "sac"}}))
    (sac / "metrics.jsonl").write_text(json.dumps({"phase": "target", "iteration": 20}) + "\n")
    for path, message in ((empty, "no metrics.jsonl"), (sac, "'sac' has no task generator")):
        assert cli.main(["pretraining", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
        assert not list(path.glob("pretraining-*"))


def test_episode_lengths_come_from_the_steps_between_logged_episodes() -> None:
    metrics = pd.DataFrame({"iteration": [20, 40, 60, 80, 85, 90, 95, 100, 105, 110]})
    assert pretraining.episode_lengths(metrics, fraction=0.2) == {"first": 20.0, "last": 5.0}


def test_a_diverging_critic_shows_in_the_sac_summary() -> None:
    its = np.arange(20, 100_001, 20)
    loss = np.where((its > 40_000) & (its < 60_000), 1e9, 0.01)
    metrics = pd.DataFrame({"iteration": its, "skill/critic_loss": loss,
                            "skill/alpha": np.logspace(-6, 1, len(its))})
    health = pretraining.sac_health(metrics)
    assert health["critic_loss_max"] == pytest.approx(1e9)
    assert 40_000 < health["critic_loss_max_at"] < 60_000
    assert health["critic_loss_last"] == health["critic_loss_median"] == pytest.approx(0.01)
    assert health["alpha_min"] < 1e-3 and health["alpha_max"] > 9
    assert pretraining.sac_health(metrics.drop(columns="skill/critic_loss")) == {}
    flat = metrics.rename(columns=lambda c: c.replace("skill/", "sac/"))   # the SAC baseline's
    assert pretraining.sac_health(flat, "sac/") == health and pretraining.sac_health(flat) == {}
