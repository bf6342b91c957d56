"""Scripted oracle policies: the public entry point over both families, and the rollout.

Each family's oracle lives beside its task (push.py, tidy.py); it reads the true task parameters,
proves the target tasks are physically solvable with the learners' action interface, and its
return is the reference line of the figures. `episode_return` rolls out a policy (the oracle, or
`uniform_policy`: the floor every learner must beat) for one episode; `python -m slidebench.demo`
and `python -m slidebench.figures oracle` both measure returns with it.
"""

from __future__ import annotations

from collections.abc import Callable

import dm_env
import numpy as np
from dm_env import specs

from slidebench.envs.tabletop import TabletopEnvironment

Policy = Callable[[dm_env.TimeStep], np.ndarray]


def oracle(name_or_env: str | TabletopEnvironment) -> Policy:
    """A callable timestep -> action for an environment (or a fresh one made from a name)."""
    if isinstance(name_or_env, str):
        from slidebench.envs.registry import make_env

        name_or_env = make_env(name_or_env)
    return name_or_env.task.make_oracle()


def uniform_policy(spec: specs.BoundedArray, rng: np.random.Generator) -> Policy:
    """Uniform-random actions within an action spec: the floor every learner must beat."""
    low, high = spec.minimum, spec.maximum
    return lambda _timestep: rng.uniform(low, high)


def episode_return(env: dm_env.Environment, policy: Policy) -> float:
    """Undiscounted return of one episode of `policy` (timestep -> action), from a reset."""
    timestep = env.reset()
    total = 0.0
    while not timestep.last():
        timestep = env.step(policy(timestep))
        total += float(timestep.reward)
    return total
