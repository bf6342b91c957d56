"""Flat parameter vectors, a functional Adam and optional whole-graph compilation: the pieces
every learner's pure update is written with (SAC, DQN).

An update is one pure function of (parameters, targets, Adam moments, Adam step scalars, batch)
returning their new values, so that it can be compiled as one graph (PERFORMANCE_NOTES:
`torch.optim` always breaks the graph): the trainable numbers of several modules live end to end in
one flat vector (`ParamVector`), the modules are shape templates called through
`torch.func.functional_call`, and Adam is written out on tensors (`adam_step`, its state
`FlatAdam`).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch._inductor.runtime.cache_dir_utils import default_cache_dir
from torch.func import functional_call

Tensor = torch.Tensor
Params = Mapping[str, Mapping[str, Tensor]]
"""Per module of a `ParamVector`, its parameters by name."""
_INDUCTOR_CACHE = Path(__file__).resolve().parents[2] / ".cache" / "inductor"
_CACHE_VARIABLE = "TORCHINDUCTOR_CACHE_DIR"


@dataclass(frozen=True)
class FlatSpec:
    """Names, shapes and offsets of a module's parameters inside one flat float32 vector."""

    names: tuple[str, ...]
    shapes: tuple[torch.Size, ...]
    offsets: tuple[int, ...]
    size: int

    @classmethod
    def of(cls, module: nn.Module) -> FlatSpec:
        names, shapes, offsets, size = [], [], [], 0
        for name, p in module.named_parameters():
            names.append(name)
            shapes.append(p.shape)
            offsets.append(size)
            size += p.numel()
        return cls(tuple(names), tuple(shapes), tuple(offsets), size)

    def views(self, flat: Tensor) -> dict[str, Tensor]:
        """The parameters as views into `flat` (its first `size` entries)."""
        return {
            name: flat[off:off + shape.numel()].view(shape)
            for name, shape, off in zip(self.names, self.shapes, self.offsets, strict=True)
        }


class ParamVector:
    """Several named modules whose parameters are laid end to end in one flat vector."""

    def __init__(self, modules: Mapping[str, nn.Module]) -> None:
        self.modules = dict(modules)
        self.specs = {key: FlatSpec.of(m) for key, m in self.modules.items()}
        self.starts: dict[str, int] = {}
        start = 0
        for key, spec in self.specs.items():
            self.starts[key] = start
            start += spec.size
        self.size = start

    def pack(self) -> Tensor:
        """The modules' current parameters as one new flat vector."""
        return torch.cat([p.detach().reshape(-1) for m in self.modules.values()
                          for p in m.parameters()])

    def unflatten(self, flat: Tensor) -> dict[str, dict[str, Tensor]]:
        """Per module, its parameters as views into `flat`."""
        return {key: spec.views(flat[self.starts[key]:]) for key, spec in self.specs.items()}

    def call(self, key: str, params: Params, *args: Tensor) -> Tensor:
        """Evaluate module `key` with the given (unflattened) parameters."""
        return functional_call(self.modules[key], dict(params[key]), args, tie_weights=False)

    def named(self, flat: Tensor) -> dict[str, Tensor]:
        """`{"module.param": tensor}` copies, the readable form used in checkpoints."""
        return {f"{key}.{name}": t.clone()
                for key, params in self.unflatten(flat).items() for name, t in params.items()}

    def from_named(self, named: Mapping[str, Tensor]) -> Tensor:
        """Inverse of `named`: one flat vector in this vector's order."""
        keys = [f"{key}.{name}" for key, spec in self.specs.items() for name in spec.names]
        if sorted(keys) != sorted(named):
            raise ValueError("parameter names do not match this network layout")
        return torch.cat([named[k].reshape(-1) for k in keys])


def leaves(params: Params) -> list[Tensor]:
    """All parameter views of `ParamVector.unflatten`, in flat-vector order."""
    return [t for module in params.values() for t in module.values()]


def adam_scalars(step: int, lr: float, betas: tuple[float, float]) -> Tensor:
    """[lr / (1 - beta1^t), sqrt(1 - beta2^t)] for the t-th Adam step, in double precision like
    `torch.optim.Adam`. Computed outside the compiled graph: inside it, inductor recomputes the
    powers for every vector of parameters."""
    beta1, beta2 = betas
    return torch.tensor([lr / (1 - beta1**step), math.sqrt(1 - beta2**step)])


def adam_step(
    theta: Tensor, grad: Tensor, exp_avg: Tensor, exp_avg_sq: Tensor, scalars: Tensor,
    betas: tuple[float, float], eps: float,
) -> tuple[Tensor, Tensor, Tensor]:
    """One Adam step (Kingma & Ba 2015) on a flat vector, computed as `torch.optim.Adam` does.

    `scalars` comes from `adam_scalars`; returns new (theta, exp_avg, exp_avg_sq) and leaves the
    inputs untouched.
    """
    beta1, beta2 = betas
    step_size, bias_correction2_sqrt = scalars[0], scalars[1]
    exp_avg = exp_avg.lerp(grad, 1 - beta1)
    exp_avg_sq = exp_avg_sq * beta2 + (1 - beta2) * (grad * grad)
    denom = exp_avg_sq.sqrt() / bias_correction2_sqrt + eps
    return theta - step_size * (exp_avg / denom), exp_avg, exp_avg_sq


class FlatAdam:
    """Adam's moments and step count for one flat parameter vector: the state a pure update
    takes (`exp_avg`, `exp_avg_sq`, `scalars()`) and the owner stores back (`exp_avg`,
    `exp_avg_sq`), checkpointed as {"exp_avg", "exp_avg_sq", "step"}."""

    def __init__(self, like: Tensor, lr: float, betas: tuple[float, float]) -> None:
        self.lr, self.betas = lr, betas
        self.exp_avg = torch.zeros_like(like)
        self.exp_avg_sq = torch.zeros_like(like)
        self.step = 0

    def scalars(self) -> Tensor:
        """Count one more step and return its `adam_scalars` on the moments' device."""
        self.step += 1
        return adam_scalars(self.step, self.lr, self.betas).to(self.exp_avg.device)

    def state_dict(self) -> dict[str, Any]:
        return {"exp_avg": self.exp_avg.clone(), "exp_avg_sq": self.exp_avg_sq.clone(),
                "step": self.step}

    def load_state_dict(self, state: Mapping[str, Any], like: Tensor) -> None:
        """Restore moments saved for a parameter vector shaped like `like` (on its device)."""
        if state["exp_avg"].shape != like.shape:
            raise ValueError("Adam state does not match the parameter vector")
        self.exp_avg = state["exp_avg"].clone().to(like.device)
        self.exp_avg_sq = state["exp_avg_sq"].clone().to(like.device)
        self.step = int(state["step"])


def _use_repo_inductor_cache() -> None:
    """Keep inductor's compiled kernels in the checkout's .cache/ (notes: not the system tmp), so
    that runs on any node sharing the checkout reuse them, unless the user chose a directory.

    Importing torch._dynamo already writes torch's default (under the system tmp) into the
    variable, so a value equal to that default counts as unset. Outside a checkout (an installed
    wheel) torch's default stays.
    """
    if not (_INDUCTOR_CACHE.parents[1] / "pyproject.toml").is_file():
        return
    current = os.environ.get(_CACHE_VARIABLE)
    if current is None or os.path.abspath(current) == os.path.abspath(default_cache_dir()):
        os.environ[_CACHE_VARIABLE] = str(_INDUCTOR_CACHE)


_FALLBACKS: list[str] = []


def compile_fallbacks() -> list[str]:
    """Every compile failure of this process so far (function and error), oldest first: a run
    records them in its status.json, since eager and compiled runs differ in float rounding."""
    return list(_FALLBACKS)


class CompiledOrEager:
    """Calls `fn` compiled as one graph, or eagerly; a failed compile warns and falls back.

    Compilation happens on the first call (and again for each new input shape). Until a compiled
    call has succeeded, any exception is taken as a compile failure (missing C++ compiler,
    unsupported op, ...), so the learner keeps working; afterwards exceptions propagate as usual.
    With `grad` (updates, which take gradients themselves) calls run with grad mode on; without
    it (acting) under `torch.no_grad`.
    """

    def __init__(self, fn: Callable[..., Any], compile: bool, grad: bool = True) -> None:
        self._eager = fn
        self._fn = fn
        self._verified = not compile
        self._grad_mode = torch.enable_grad if grad else torch.no_grad
        self._tracing: AbstractContextManager[Any] = nullcontext()
        if compile and grad:
            # trace_autograd_ops lets dynamo put `torch.autograd.grad` inside the graph; entered
            # on every call (6 us) so that a recompile, e.g. for a new batch size, also sees it.
            # Acting (no grad) takes no gradients and skips it: it runs every env step.
            self._tracing = torch._dynamo.config.patch(trace_autograd_ops=True)
        if compile:
            _use_repo_inductor_cache()
            # fallback_random: any random op inside the graph draws from ATen's generator, as in
            # eager mode (ours draw noise outside the graph, so this only guards future edits).
            self._fn = torch.compile(
                fn, fullgraph=True, dynamic=False,
                options={"cpp_wrapper": True, "fallback_random": True},
            )

    @property
    def compiled(self) -> bool:
        """Whether calls run the compiled graph (False for eager or after a fallback)."""
        return self._fn is not self._eager

    def __call__(self, *args: Any) -> Any:
        with self._grad_mode(), self._tracing:
            if self._verified:
                return self._fn(*args)
            try:
                out = self._fn(*args)
            except Exception as exc:  # any failure to compile means: run eagerly
                warnings.warn(f"torch.compile failed, running the update eagerly: {exc!r}",
                              RuntimeWarning, stacklevel=2)
                _FALLBACKS.append(f"{getattr(self._eager, '__qualname__', self._eager)}: "
                                  f"{exc!r}"[:300])
                self._fn = self._eager
                out = self._eager(*args)
            self._verified = True
            return out
