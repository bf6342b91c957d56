"""Uniform baseline (paper, "Baselines"): SLIDE's pipeline without its task generator.

"Uniformly samples tasks from the parameterized task space without using a learned task
generator": every pre-training episode draws z ~ Uniform(K) and w ~ Uniform(W), and the skills are
trained by SAC on the sampled task's own reward; the target stage is SLIDE's. This is
`slidebench.methods.slide.Slide` with `generator: uniform` forced (the class is reused, not copied),
so the two differ in nothing else. SLIDE's task discriminator still takes its steps (it only feeds
the generator, which is unused here; its loss and accuracy are logged as a diagnostic).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from slidebench.methods import register
from slidebench.methods.slide import Slide, SlideConfig


@dataclass(frozen=True)
class UniformConfig(SlideConfig):
    """SLIDE's settings with the generator fixed to uniform sampling (uniform.yaml has no
    `generator` key)."""

    generator: Any = "uniform"
    """Always "uniform". Typed Any, not SLIDE's choice of two, so that every other value gets the
    message below rather than an offer of "learned"."""

    def __post_init__(self) -> None:
        if self.generator != "uniform":
            raise ValueError(f"method.generator: got {self.generator!r}; the Uniform baseline "
                             "always samples tasks uniformly (use method=slide for a learned "
                             "generator)")


@register("uniform")
class Uniform(Slide):
    """SLIDE built from `UniformConfig` (see the module docstring)."""

    config = UniformConfig
