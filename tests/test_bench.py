"""The iteration benchmark runs the real loop and its per-part breakdown adds up.

Behaviour only: how one timing compares with another (the SAC update against acting, the floor
against the iteration) depends on the machine's load and is what the benchmark reports, not what
a test may assert.
"""

from __future__ import annotations

import pytest

from slidebench.bench.__main__ import main


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_iteration_benchmark_splits_an_iteration_into_its_parts() -> None:
    out = main(["iteration", "--eager", "--iterations", "60", "--env-seconds", "0.5",
                "method.stage.warmup=20", "method.n_skills=4", "method.episode_buffer=16",
                "method.generator_learner.batch_size=8", "method.sac.batch_size=16"])
    assert out["iterations"] >= 60 and out["iterations_per_s"] > 0
    parts = [out[f"{name}_ms"] for name in ("act", "observe", "end_episode", "rest")]
    assert all(ms > 0 for ms in parts), parts
    assert sum(parts) == pytest.approx(out["ms_per_iteration"])
    assert out["env_share"] == pytest.approx(out["iterations_per_s"] / out["env_steps_per_s"])
    # the floor is the env step and the SAC update, each timed alone
    assert out["sac_update_ms"] > 0
    assert out["floor_ms"] == pytest.approx(out["env_ms_per_step"] + out["sac_update_ms"])
    assert out["over_floor"] == pytest.approx(out["ms_per_iteration"] / out["floor_ms"])
