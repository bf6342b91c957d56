"""Hydra configs of slidebench, and the learner config nodes registered from their dataclasses.

Each learner's defaults live once, in its config dataclass (with their sources in its docstrings).
They are stored here as hydra nodes in the group `learner`, so a method config pulls them in with
`defaults: [/learner/sac@sac, ...]`; every key then exists (`method.sac.lr=1e-3` needs no `+`), an
unknown key fails at composition, and `slidebench.config.build` checks the values' types. Besides
the shared learners below, a method registers its own (`register(name, learner_configs=...)`,
e.g. DIAYN's `diayn_discriminator`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from hydra.core.config_store import ConfigStore

from slidebench.learners.discriminator import DiscriminatorConfig
from slidebench.learners.dqn import DQNConfig
from slidebench.learners.generator import GeneratorConfig
from slidebench.learners.sac import SACConfig
from slidebench.methods import learner_configs
from slidebench.methods.schema import StageConfig

LEARNER_CONFIGS: dict[str, type] = {
    "sac": SACConfig, "dqn": DQNConfig, "generator": GeneratorConfig,
    "discriminator": DiscriminatorConfig, "stage": StageConfig,
}


def defaults_of(cls: type) -> dict[str, Any]:
    """A dataclass's defaults as a plain config node (tuples as lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        value = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc,operator]
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def register_learner_configs() -> None:
    store = ConfigStore.instance()
    for name, cls in {**LEARNER_CONFIGS, **learner_configs()}.items():
        store.store(group="learner", name=name, node=defaults_of(cls))


register_learner_configs()
