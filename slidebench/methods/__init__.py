"""Method registry: every module in this package registers its adapter with `@register(name)`.

Adding a method = one module here + one config file slidebench/conf/method/<name>.yaml; modules
are imported on first lookup, so nothing else needs editing.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import Any

_REGISTRY: dict[str, Callable[..., Any]] = {}
_NOT_METHODS = {"protocol"}


def register(name: str) -> Callable[[type], type]:
    """Class decorator: make a method adapter available to the loop under `name`."""

    def add(cls: type) -> type:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"method {name!r} is registered twice")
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


def get(name: str) -> Callable[..., Any]:
    """The constructor `(info: EnvInfo, cfg: Mapping, seed: int, device: str) -> Method`."""
    available = methods()
    if name not in available:
        raise ValueError(f"unknown method {name!r}; valid: {', '.join(sorted(available))}")
    return available[name]
