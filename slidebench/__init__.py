"""slidebench: a reproducible benchmark harness for SLIDE (Fang et al., RSS 2021).

Public API: `make_env`, `env_names`, `task_space`, `oracle`, `targets`, loaded on first use, so
that importing a light module (results, sweep planning) does not load MuJoCo. Every family and
target is registered with Gymnasium as `slidebench/<Name>-v0` on import.
"""

import importlib
import os
from typing import Any

# The one import-time setting: MuJoCo and dm_control pick their GL backend when first imported,
# and any submodule may import them first; EGL renders headless (a user's own choice is kept).
os.environ.setdefault("MUJOCO_GL", "egl")

from slidebench.envs.gym_adapter import register_all  # noqa: E402

register_all()

_API = {"env_names": "slidebench.envs.spec", "make_env": "slidebench.envs.registry",
        "oracle": "slidebench.envs.oracle", "targets": "slidebench.envs.spec",
        "task_space": "slidebench.envs.spec"}
__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module 'slidebench' has no attribute {name!r}")
    return getattr(importlib.import_module(_API[name]), name)
