"""Tiny pre-training runs and their drawn summaries, shared by the pre-training, feasibility and
partition tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from slidebench.figures import __main__ as cli
from slidebench.run import run

TINY = ["budget.pretrain_iters=200", "budget.checkpoint_every=100", "pretrain_only=true",
        "record=false", "method.n_skills=4", "method.episode_buffer=16",
        "method.generator_learner.batch_size=8", "method.discriminator.batch_size=8",
        "method.sac.batch_size=16", "method.stage.warmup=40"]


def tiny_run(run_config: Any, path: Path, method: str) -> Path:
    """A finished 200-iteration pre-training run of `method` (slide or uniform) on PushEnv."""
    return run(run_config(f"method={method}", "task=PushEnv-A", f"run_dir={path}", *TINY))


def drawn(run_dir: Path, *extra: str) -> dict[str, Any]:
    """Run the command through the dispatcher; the summary it wrote (after checking its files)."""
    assert cli.main(["pretraining", str(run_dir), *extra]) == 0
    out = Path(extra[extra.index("--out") + 1]) if "--out" in extra else run_dir
    for suffix in ("png", "pdf", "json"):
        assert (out / f"pretraining-PushEnv.{suffix}").stat().st_size > 0
    return json.loads((out / "pretraining-PushEnv.json").read_text())
