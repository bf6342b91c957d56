"""What a method declares beside the protocol's calls: the schema of its config and its contract.

Two optional class attributes, next to `pretrains`:

- `config`: a frozen dataclass extending `MethodConfig`, one field per top-level key of the
  method's yaml (a field typed as a dataclass is a learner section). `slidebench.run.validate`
  builds it from the run's `method` mapping before any compute, so an unknown key or a value of
  the wrong type is one ValueError naming the key; the method builds its own copy with
  `configure`. A method that declares none takes no keys but the shared `stage` section.
- `contract`: a `Contract`, what the registry-wide tests (tests/test_methods.py) may expect of
  the method beyond what every method owes the loop. A method that declares none is held to the
  protocol alone.

Both are read through `config_of` and `contract_of`, which supply those defaults.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from slidebench.config import build

C = TypeVar("C", bound="MethodConfig")


@dataclass
class StageConfig:
    """Replay and update schedule shared by pre-training and the target stage."""

    replay_capacity: int = 1_000_000
    """Transitions kept per replay buffer; our choice: the paper's 500k/800k runs fit entirely."""
    warmup: int = 1_000
    """Steps before the first gradient update; the scale profiles set it (paper: 5,000, CleanRL's
    `learning_starts` for SAC)."""
    uniform_warmup: bool = True
    """A SAC learner trained from scratch (the flat SAC baseline, every pre-training's skills)
    acts uniformly at random over the action bounds until its warmup ends, as SAC's reference
    implementations do (softlearning's initial exploration policy, CleanRL, SB3). False: its own
    freshly initialised policy acts, whose targets stay within ~3 cm of the workspace's centre
    (measured on PushEnv-A with the old 0.25 m workspace top: 2.5 % of such episodes touched an
    object, 12.5 % of uniform ones). The target stage's hierarchy always acts through its
    skills: pre-trained skills are what it tests, and HRL's randomly initialised skills are its
    exploration (paper, "Baselines")."""
    updates_per_step: int = 1
    """Gradient updates per environment step (Algorithm 1: one update per step)."""
    time_limit: Literal["bootstrap", "terminal"] = "terminal"
    """What the 20-step time limit is to the learners' targets. "terminal" (default): the last
    step's target stops there. Paper, "Experiments": "each episode terminates after 20 steps";
    and measured (PushEnv-A, SAC, seed 0, paper budget): bootstrapping, SAC peaked at 0.68 at 170k
    and fell to 0.0-0.43 from 190k on, its critic loss 20-fold up, while with a terminal limit it
    returned 0.84-1.24 at every evaluation from 110k to 310k (README, "Paper-budget spot
    check"). "bootstrap": partial-episode bootstrapping (Pardo et al. 2018, "Time Limits in
    Reinforcement Learning"), the values of the endless task, which these observations (no
    time in them) cannot tell apart from the 20-step one."""
    finetune_skills: bool = True
    """Finetune the skill policies on the target reward (paper, "Background"); off: frozen skills."""


@dataclass(frozen=True)
class MethodConfig:
    """The keys every method's config has: the scale profiles (slidebench/conf/scale/*.yaml) set
    `method.stage.replay_capacity` and `method.stage.warmup` whatever the method, so a method that
    does not use the schedule still accepts it. A method's own config extends this class."""

    stage: StageConfig = field(default_factory=StageConfig)
    """The replay and update schedule of both stages."""


@dataclass(frozen=True)
class Contract:
    """What the registry-wide tests may expect of a method beyond the protocol.

    Every method, whatever it declares here, must act within the env's action bounds, repeat a
    run exactly under the same seed, resume exactly from a checkpoint of either stage, reject an
    unknown `method.*` key before compute, and write skills.pt exactly when it `pretrains`.
    """

    metrics: tuple[str, ...] = ()
    """Prefixes of the training metrics it reports in a run of a few hundred steps (SAC's updates
    under "skill/" or "sac/", ...): the tests want at least one metric under each. Empty: it
    reports none of its own (the loop logs every training episode's return regardless)."""
    spans_actions: bool = False
    """Its training actions reach both halves of every action dimension's range, TidyEnv's
    finger command [0, 1] included (an adapter that emits [-1, 1] actions unmapped would clip
    half of them to "fully open"). False for a method that may not, such as a constant one."""


def config_of(method: Callable[..., Any]) -> type[MethodConfig]:
    """The config dataclass a method class declares as `config` (default: `MethodConfig`)."""
    config = getattr(method, "config", MethodConfig)
    if not (isinstance(config, type) and issubclass(config, MethodConfig)):
        raise TypeError(f"{_name(method)}.config: got {config!r}, expected a frozen dataclass "
                        "extending slidebench.methods.schema.MethodConfig")
    return config


def contract_of(method: Callable[..., Any]) -> Contract:
    """The `Contract` a method class declares as `contract` (default: `Contract()`)."""
    contract = getattr(method, "contract", Contract())
    if not isinstance(contract, Contract):
        raise TypeError(f"{_name(method)}.contract: got {contract!r}, expected a "
                        "slidebench.methods.schema.Contract")
    return contract


def configure(schema: type[C], cfg: Mapping[str, Any] | None, device: str = "cpu") -> C:
    """`schema` built from the `method` mapping of a run config, every key and value checked.

    The mapping's `name` (which method) is dropped. The run's torch device goes into every
    section that has a `device` field, whatever the yaml says. An unknown key or a wrong value
    raises a ValueError naming `method` or `method.<section>` and the allowed keys or type.
    """
    mapping = {key: value for key, value in (cfg or {}).items() if key != "name"}
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        section, raw = hints[f.name], mapping.get(f.name)
        if _has_device(section) and (raw is None or isinstance(raw, Mapping)):
            mapping[f.name] = {**(raw or {}), "device": device}
    return build(schema, mapping, "method")


def _name(method: Callable[..., Any]) -> str:
    return getattr(method, "__qualname__", repr(method))


def _has_device(annotation: Any) -> bool:
    return (isinstance(annotation, type) and dataclasses.is_dataclass(annotation)
            and any(f.name == "device" for f in dataclasses.fields(annotation)))
