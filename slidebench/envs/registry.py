"""`make_env`: one entry point from a family or target name to a composer environment."""

from __future__ import annotations

from slidebench.envs.push import PushTask
from slidebench.envs.spec import env_names, targets, task_space
from slidebench.envs.tabletop import (
    ParamsSource,
    TabletopEnvironment,
    TabletopTask,
    make_environment,
)
from slidebench.envs.tidy import TidyTask

TASKS: dict[str, type[TabletopTask]] = {"PushEnv": PushTask, "TidyEnv": TidyTask}


def family_of(name: str) -> str:
    """The family a family or target name belongs to."""
    if name in TASKS:
        return name
    target = targets().get(name)
    if target is None:
        raise ValueError(f"unknown environment {name!r}; valid: {', '.join(env_names())}")
    return target.family


def make_env(name: str, *, seed: int | None = None,
             params: ParamsSource = None) -> TabletopEnvironment:
    """A dm_env environment for a family ("PushEnv") or a target ("PushEnv-A").

    `params`: a dict (one fixed task), a callable `rng -> dict` called at every reset with a
    numpy Generator (how a task generator plugs in), or None (uniform over the family's space, or
    the target's own parameters). The episode's parameters are `env.task.params`.
    """
    family = family_of(name)
    if name != family:
        if params is not None:
            raise ValueError(f"{name} is a target task with fixed parameters; pass params to "
                             f"the family {family!r} instead")
        params = targets()[name].params
    if params is not None and not callable(params) and not isinstance(params, dict):
        raise ValueError(f"params must be a dict, a callable rng -> dict, or None; got "
                         f"{type(params).__name__}")
    task = TASKS[family](task_space(family), params, seed)
    return make_environment(task, seed)
