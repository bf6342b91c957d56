"""A hard partition of the task space: each skill trains on one fixed mode of W, from the start.

The paper ("Skill Learning in Diversified Environments") names this alternative to a learned
g(w|z) and sets it aside: "we can partition W into multiple modes and pair each skill with a mode
of tasks. While a hard partition of the task space could be sub-optimal, ...". Here it is a probe
(`method.generator: partition`): every skill gets tasks of consistent semantics from its first
episode, so pre-training with it says whether the skill learner can learn from consistent tasks
at all, apart from whether g ever makes them consistent.

A mode fixes each categorical parameter to one value and confines each continuous parameter to
one of `bins` equal sub-intervals of its range, all drawn uniformly and independently per skill.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from slidebench.envs.spec import Params, TaskSpace


@dataclass(frozen=True)
class Mode:
    """One skill's part of W: a value per categorical parameter, an interval per continuous one."""

    values: dict[str, str]
    intervals: dict[str, tuple[float, float]]

    def sample(self, rng: np.random.Generator, order: Sequence[str]) -> Params:
        """w ~ Uniform(mode), keyed in `order`: the fixed values and a draw from each interval."""
        return {name: self.values[name] if name in self.values
                else float(rng.uniform(*self.intervals[name])) for name in order}


class Partition:
    """K modes of a task space drawn from a seed (two skills may share one). Its state, saved in
    skills.pt beside the skills, is the modes themselves, so figures read them from the run."""

    def __init__(self, space: TaskSpace, n_skills: int, bins: int, seed: int) -> None:
        if bins < 1:
            raise ValueError(f"method.partition_bins: got {bins}, expected a positive integer "
                             "(equal sub-intervals per continuous task parameter)")
        self.space, self.bins = space, bins
        rng = np.random.default_rng(seed)
        self.modes = []
        for _ in range(n_skills):
            values, intervals = {}, {}
            for p in space.parameters:
                if p.kind == "categorical":
                    values[p.name] = p.choices[int(rng.integers(len(p.choices)))]
                else:
                    width = (p.high - p.low) / bins
                    start = p.low + width * int(rng.integers(bins))
                    intervals[p.name] = (start, start + width)
            self.modes.append(Mode(values, intervals))

    def task_for(self, z: int) -> Callable[[np.random.Generator], Params]:
        """Skill z's task sampler: w ~ Uniform(mode z)."""
        return partial(self.modes[z].sample, order=self.space.names)

    def state_dict(self) -> dict[str, Any]:
        return {"bins": self.bins, "modes": [{"values": dict(m.values),
                                              "intervals": {k: list(v) for k, v in m.intervals.items()}}
                                             for m in self.modes]}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.bins = int(state["bins"])
        self.modes = [Mode(dict(m["values"]), {k: (float(lo), float(hi))
                                                for k, (lo, hi) in m["intervals"].items()})
                      for m in state["modes"]]
