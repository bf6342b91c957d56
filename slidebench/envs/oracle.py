"""Scripted oracle policies: the public entry point over both families.

Each family's oracle lives beside its task (push.py, tidy.py); it reads the true task parameters,
proves the target tasks are physically solvable with the learners' action interface, and its
return is the reference line of the figures.
"""

from __future__ import annotations

from collections.abc import Callable

import dm_env
import numpy as np

from slidebench.envs.tabletop import TabletopEnvironment

Policy = Callable[[dm_env.TimeStep], np.ndarray]


def oracle(name_or_env: str | TabletopEnvironment) -> Policy:
    """A callable timestep -> action for an environment (or a fresh one made from a name)."""
    if isinstance(name_or_env, str):
        from slidebench.envs.registry import make_env

        name_or_env = make_env(name_or_env)
    return name_or_env.task.make_oracle()
