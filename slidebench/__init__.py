"""slidebench: a reproducible benchmark harness for SLIDE (Fang et al., RSS 2021).

Public API: `make_env`, `task_space`, `oracle`, `targets`; every family and target is registered
with Gymnasium as `slidebench/<Name>-v0` on import.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")   # headless rendering; must precede mujoco's GL import

from slidebench.envs.gym_adapter import register_all  # noqa: E402
from slidebench.envs.oracle import oracle  # noqa: E402
from slidebench.envs.registry import env_names, make_env  # noqa: E402
from slidebench.envs.spec import targets, task_space  # noqa: E402

register_all()

__all__ = ["env_names", "make_env", "oracle", "targets", "task_space"]
