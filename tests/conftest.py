"""Shared test setup: one torch thread, headless rendering, a hydra config composer."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402
from hydra import compose, initialize_config_module  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture
def run_config():
    """`run_config(*overrides)` -> the resolved run config as `python -m slidebench.run` builds it."""

    def make(*overrides: str) -> dict:
        with initialize_config_module("slidebench.conf", version_base=None):
            cfg = compose("run", overrides=["progress=false", *overrides])
        return OmegaConf.to_container(cfg, resolve=True)

    return make


@pytest.fixture
def table_in_reach(monkeypatch: pytest.MonkeyPatch) -> None:
    """Workspaces whose z range reaches 1 cm below the table top (the floor before issue 15), so
    that an action can drive the fingertip into the table and the collision path runs."""
    from slidebench.envs.push import PushTask
    from slidebench.envs.tabletop import Workspace
    from slidebench.envs.tidy import TidyTask

    for task in (PushTask, TidyTask):
        low, high = task.workspace.low, task.workspace.high
        monkeypatch.setattr(task, "workspace", Workspace(low=(low[0], low[1], -0.01), high=high))
