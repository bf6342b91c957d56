"""Method registry: every module in this package registers its adapter with `@register(name)`.

Adding a method = one module here + one config file slidebench/conf/method/<name>.yaml; modules
are imported on first lookup, so nothing else needs editing. `python -m slidebench.methods new
NAME` writes both (slidebench/methods/__main__.py). What a method declares besides the protocol,
its config's schema and its contract with the tests, is described in `slidebench.methods.schema`.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping
from typing import Any

_REGISTRY: dict[str, Callable[..., Any]] = {}
_LEARNER_CONFIGS: dict[str, type] = {}
_NOT_METHODS = {"protocol", "schema", "hierarchy", "offpolicy"}   # modules of pieces


def register(name: str, learner_configs: Mapping[str, type] | None = None
             ) -> Callable[[type], type]:
    """Class decorator: make a method adapter available to the loop under `name`.

    `learner_configs` names the config dataclasses of the method's own learners (beyond the shared
    ones in `slidebench.conf`); each becomes the hydra node `/learner/<key>` that the method's yaml
    pulls in, so its defaults live once, in the dataclass.
    """

    def add(cls: type) -> type:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"method {name!r} is registered twice")
        for key, config in (learner_configs or {}).items():
            if _LEARNER_CONFIGS.get(key, config) is not config:
                raise ValueError(f"learner config {key!r} is registered twice")
            _LEARNER_CONFIGS[key] = config
        _REGISTRY[name] = cls
        return cls

    return add


def _discover() -> None:
    for info in pkgutil.iter_modules(__path__):
        if info.name not in _NOT_METHODS and not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


def methods() -> dict[str, Callable[..., Any]]:
    """All registered method constructors by name."""
    _discover()
    return dict(_REGISTRY)


def learner_configs() -> dict[str, type]:
    """The methods' own learner config dataclasses by node name (see `register`)."""
    _discover()
    return dict(_LEARNER_CONFIGS)


def get(name: str) -> Callable[..., Any]:
    """The constructor `(info: EnvInfo, cfg: Mapping, seed: int, device: str) -> Method`."""
    available = methods()
    if name not in available:
        raise ValueError(f"unknown method {name!r}; valid: {', '.join(sorted(available))}")
    return available[name]
