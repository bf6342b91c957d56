"""Behaviour fingerprints: SHA-256 of `eval.csv` and `metrics.jsonl` of smoke runs of every
registered method on one target per family, so that a refactor can prove it changed no number.

`python tests/fingerprints.py` records them into tests/fingerprints.json for this machine's
platform (floating-point results differ between CPU instruction sets and library versions, so a
record is only compared where it was made); tests/test_fingerprints.py compares. Re-record only
for a change that is meant to alter behaviour, and say so in its commit: that drops the other
platforms' records, which the change made stale. `--add-platform` keeps them, to record one more
platform for unchanged behaviour.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from hydra import compose, initialize_config_module  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from slidebench import methods  # noqa: E402
from slidebench.run import run  # noqa: E402

RECORD = Path(__file__).with_name("fingerprints.json")
TASKS = ("PushEnv-B", "TidyEnv-A")
FILES = ("eval.csv", "metrics.jsonl")
METHODS = sorted(name for name, cls in methods.methods().items()
                 if cls.__module__.startswith(f"{methods.__name__}."))


def _cpu_flags() -> str:
    """A short digest of the CPU's feature flags (Linux), so another CPU generation is another
    platform even where torch picks the same kernels."""
    cpuinfo = Path("/proc/cpuinfo")
    flags = next((line for line in cpuinfo.read_text().splitlines() if line.startswith("flags")),
                 "") if cpuinfo.is_file() else ""
    return hashlib.sha256(" ".join(sorted(flags.split(":")[-1].split())).encode()).hexdigest()[:8]


def platform() -> str:
    """What the bytes of a run depend on besides the code: CPU kernels and library versions."""
    return (f"cpu={torch.backends.cpu.get_cpu_capability()}/{_cpu_flags()} torch={torch.__version__} "
            f"mujoco={mujoco.__version__} numpy={np.__version__}")


def fingerprint(method: str, task: str) -> dict[str, str]:
    """Hashes of the files of a seed-0 smoke run (no recording, one thread)."""
    torch.set_num_threads(1)
    with initialize_config_module("slidebench.conf", version_base=None):
        cfg = compose("run", overrides=["progress=false", "record=false", "scale=smoke",
                                        f"method={method}", f"task={task}", "seed=0"])
    config = OmegaConf.to_container(cfg, resolve=True)
    with tempfile.TemporaryDirectory() as tmp:
        path = run({**config, "run_dir": str(Path(tmp) / "run")})   # type: ignore[dict-item]
        return {name: hashlib.sha256((path / name).read_bytes()).hexdigest() for name in FILES}


def record(keep_others: bool = False) -> dict[str, dict[str, dict[str, str]]]:
    """Every method on every task of TASKS, under this platform's key (with `keep_others`, the
    other platforms' records stay)."""
    saved = json.loads(RECORD.read_text()) if keep_others and RECORD.is_file() else {}
    saved[platform()] = {m: {t: fingerprint(m, t) for t in TASKS} for m in METHODS}
    RECORD.write_text(json.dumps(saved, indent=1, sort_keys=True) + "\n")
    return saved


if __name__ == "__main__":
    record(keep_others="--add-platform" in sys.argv[1:])
    print(f"recorded {len(METHODS)} methods x {len(TASKS)} tasks for {platform()} in {RECORD}")
