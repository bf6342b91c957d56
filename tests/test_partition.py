"""`method.generator=partition`: each skill trains on its own fixed mode of the task space.

The modes themselves (in the spec's domain, fixed per skill, reproducible from the seed, saved
and restored), the tasks a SLIDE pre-training with them really runs, and the pre-training figure
and report lines drawn from such a run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pretraining_runs import TINY, drawn, tiny_run

from slidebench import loop as loop_module
from slidebench import methods
from slidebench.envs.spec import families, task_space
from slidebench.figures import pretraining, spotcheck
from slidebench.learners.generator import max_entropy
from slidebench.learners.partition import Partition
from slidebench.run import run


@pytest.mark.parametrize("family", families())
def test_each_skill_has_one_mode_inside_the_space(family: str) -> None:
    space = task_space(family)
    part = Partition(space, 64, 4, seed=3)
    rng = np.random.default_rng(0)
    for z, mode in enumerate(part.modes):
        draws = [part.task_for(z)(rng) for _ in range(20)]
        for p in space.parameters:
            seen = [w[p.name] for w in draws]
            if p.kind == "categorical":
                assert set(seen) == {mode.values[p.name]}
                continue
            lo, hi = mode.intervals[p.name]
            assert hi - lo == pytest.approx((p.high - p.low) / 4)
            assert p.low - 1e-12 <= lo and hi <= p.high + 1e-12
            assert all(lo <= v <= hi for v in seen) and np.std(seen) > 0
        for w in draws:
            assert space.validate(w) == w and list(w) == list(space.names)
    # the 64 skills do not share one mode, and the seed alone fixes them
    assert len({json.dumps(m.values, sort_keys=True) + str(sorted(m.intervals.items()))
                for m in part.modes}) > 32
    assert Partition(space, 64, 4, seed=3).modes == part.modes
    assert Partition(space, 64, 4, seed=4).modes != part.modes
    restored = Partition(space, 0, 1, seed=0)
    restored.load_state_dict(part.state_dict())
    assert restored.modes == part.modes and restored.bins == 4


def test_bins_must_be_positive() -> None:
    with pytest.raises(ValueError, match="method.partition_bins: got 0"):
        Partition(task_space("PushEnv"), 4, 0, seed=0)


def test_slide_pretrains_each_skill_in_its_mode(tmp_path: Path, run_config: Any) -> None:
    """Every pre-training episode of skill z runs a task of mode z; the generator is not trained,
    and the pre-training figure shows the modes: one-hot categories, intervals a quarter of the
    range, H(w|z) ln 4 below the uniform's per continuous parameter."""
    probes = tmp_path / "paper" / "probes"
    cfg = run_config("method=slide", "method.generator=partition", "task=PushEnv-A",
                     f"run_dir={probes / 'slide' / 'PushEnv' / 'partition' / 'seed0'}", *TINY)
    seen: list[tuple[int, dict[str, Any]]] = []

    class Watch:
        def on_episode_start(self, env: Any, context: Any, _ts: Any) -> None:
            if context.phase == "pretrain":
                seen.append((loop.method.z, dict(env.task.params)))

        def on_step(self, *_args: Any) -> None: ...

        def on_episode_end(self, *_args: Any) -> None: ...

    loop = loop_module.Loop(lambda info: methods.get("slide")(info, cfg["method"], 0), "PushEnv-A",
                            0, loop_module.Budget(200, 0, 100, 1, 10**9), observers=[Watch()])
    loop.run()
    part = loop.method.partition
    assert part is not None and len(seen) >= 10 and len({z for z, _ in seen}) > 1
    for z, params in seen:
        mode = part.modes[z]
        assert all(params[k] == v for k, v in mode.values.items())
        assert all(lo <= params[k] <= hi for k, (lo, hi) in mode.intervals.items())

    path = run(cfg)
    summary = drawn(path)
    space = task_space("PushEnv")
    assert summary["generator"] == "partition"
    continuous = [p for p in space.parameters if p.kind == "continuous"]
    uniform_cats = sum(np.log(len(p.choices)) for p in space.parameters if p.kind == "categorical")
    expected = max_entropy(space) - uniform_cats - len(continuous) * np.log(4)
    for skill in summary["skills"]:
        assert skill["entropy"] == pytest.approx(expected)
        assert all(max_p == 1.0 for max_p in skill["max_p"].values())
        for p in continuous:
            assert skill["std"][p.name] == pytest.approx((p.high - p.low) / 4 / np.sqrt(12))
    rows = [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]
    assert not any(k.startswith("generator/") for r in rows for k in r)
    lines = "\n".join(spotcheck.pretraining_lines(summary, "PushEnv"))
    assert "its own fixed mode of W (a hard partition)" in lines
    dists, source = pretraining.load_generator(pretraining.read_run(path))
    assert source.startswith("a fixed mode of W per skill from skills.pt")
    for probs in dists.probs.values():
        np.testing.assert_array_equal(probs.sum(1), 1)

    # REPORT.md: the probe beside the spot check's own SLIDE pre-training, bin by bin
    folder = tmp_path / "paper" / "spotcheck"
    tiny_run(run_config, folder / "slide" / "PushEnv" / "default" / "seed0", "slide")
    text = spotcheck.section(folder, {}, probes=probes)
    probe_part = text[text.index("### Pre-training probes"):]
    assert "| SLIDE (ours): learned g | episodes that earned any reward |" in probe_part
    assert "| SLIDE (ours): a fixed mode of W per skill | mean episode return |" in probe_part
    assert "its own fixed mode of W (a hard partition)" in probe_part
    assert "### Pre-training probes" not in spotcheck.section(folder, {})
