"""The iteration benchmark runs the real loop and its per-part breakdown adds up."""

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
    # The SAC update happens inside observe, so past the warm-up it costs more than acting.
    assert out["observe_ms"] > out["act_ms"]
    assert 0 < out["env_share"] < 1
    # the floor (env step and SAC update, each alone) is below the whole iteration
    assert 0 < out["sac_update_ms"] < out["floor_ms"] < out["ms_per_iteration"]
    assert out["over_floor"] == pytest.approx(out["ms_per_iteration"] / out["floor_ms"])
