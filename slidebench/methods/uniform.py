"""Uniform baseline (paper, "Baselines"): SLIDE's pipeline without its task generator.

"Uniformly samples tasks from the parameterized task space without using a learned task
generator": every pre-training episode draws z ~ Uniform(K) and w ~ Uniform(W), and the skills are
trained by SAC on the sampled task's own reward; the target stage is SLIDE's. This is
`slidebench.methods.slide.Slide` with `generator: uniform` forced (the class is reused, not copied),
so the two differ in nothing else. SLIDE's task discriminator still takes its steps (it only feeds
the generator, which is unused here; its loss and accuracy are logged as a diagnostic).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from slidebench.methods import register
from slidebench.methods.protocol import EnvInfo
from slidebench.methods.slide import Slide


@register("uniform")
class Uniform(Slide):
    """SLIDE with `generator: uniform` (see the module docstring)."""

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        cfg = dict(cfg)
        generator = cfg.pop("generator", "uniform")
        if generator != "uniform":
            raise ValueError(f"method.generator: got {generator!r}; the Uniform baseline always "
                             "samples tasks uniformly (use method=slide for a learned generator)")
        super().__init__(info, {**cfg, "generator": "uniform"}, seed, device)
