"""Recording benchmark: what the MCAP recorder costs per recorded step and per training iteration.

`python -m slidebench.bench record` measures, in one process, side by side:

(a) against bare environment steps: uniform-random episodes on each `--envs` environment, every
    one recorded (the worst case: no learner time to hide behind). The time inside the recorder's
    hooks (capture per step, encode + compress + write per episode, file finish) is timed apart
    from the rest, so the ratio is recorder time / everything else in the same loop.
(b) against a real training iteration: a short run of `--method` (default SLIDE) through the
    shared loop with the recorder observing every pre-training and evaluation episode, again with
    the recorder's hooks timed apart. One "iteration" is one environment step of training with
    its learner updates, plus its share of the evaluation episodes.
(c) the projected overhead of the default schedule (every evaluation episode; per pre-training
    window at most 2 episodes per skill) at each scale (conf/scale/*.yaml): recorded steps at that
    scale x measured cost per recorded step / (iterations x measured iteration time).

Also reported: steps written per second, bytes per recorded step on disk (zstd chunks). The target
is an overhead of at most 5% of a training iteration's time (issue 6).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slidebench.core import EpisodeContext, ObsLayout
from slidebench.envs.registry import family_of, make_env
from slidebench.loop import Budget, Loop, run_episode
from slidebench.record import Recorder, RunInfo, Schedule

TARGET_OVERHEAD = 0.05
EVERYTHING = 10**9          # a per-skill cap no window reaches


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `python -m slidebench.bench record`."""
    parser.add_argument("--envs", nargs="+", default=["PushEnv-A", "TidyEnv-A"],
                        help="environments for (a) (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per env in (a)")
    parser.add_argument("--method", default="slide", help="method for (b); 'none' skips (b)")
    parser.add_argument("--task", default="PushEnv-A", help="target task for (b)")
    parser.add_argument("--pretrain-iters", type=int, default=400, help="(b) pre-training iterations")
    parser.add_argument("--target-iters", type=int, default=400, help="(b) target iterations")
    parser.add_argument("--eval-episodes", type=int, default=5, help="(b) episodes per evaluation")


class TimedRecorder:
    """Forwards the loop's observer calls to a Recorder and adds up the time spent inside."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder
        self.capture_s = 0.0
        self.write_s = 0.0

    def _timed(self, fn: Callable[..., None], *args: Any) -> float:
        start = time.perf_counter()
        fn(*args)
        return time.perf_counter() - start

    def on_episode_start(self, *args: Any) -> None:
        self.capture_s += self._timed(self.recorder.on_episode_start, *args)

    def on_step(self, *args: Any) -> None:
        self.capture_s += self._timed(self.recorder.on_step, *args)

    def on_episode_end(self, *args: Any) -> None:
        self.write_s += self._timed(self.recorder.on_episode_end, *args)

    def close(self) -> None:
        self.write_s += self._timed(self.recorder.close)

    @property
    def seconds(self) -> float:
        return self.capture_s + self.write_s


def _disk_bytes(directory: Path) -> int:
    return sum(p.stat().st_size for p in directory.rglob("*.mcap*"))


def _summary(timed: TimedRecorder, wall_s: float, directory: Path) -> dict[str, Any]:
    steps = timed.recorder.steps_written
    rest = wall_s - timed.seconds
    return {"recorded_episodes": timed.recorder.episodes_written, "recorded_steps": steps,
            "recorder_s": round(timed.seconds, 4), "rest_s": round(rest, 4),
            "us_per_recorded_step": round(1e6 * timed.seconds / max(steps, 1), 1),
            "capture_us_per_step": round(1e6 * timed.capture_s / max(steps, 1), 1),
            "write_us_per_step": round(1e6 * timed.write_s / max(steps, 1), 1),
            "steps_written_per_s": round(steps / max(timed.write_s, 1e-9)),
            "bytes_per_step": round(_disk_bytes(directory) / max(steps, 1)),
            "overhead": round(timed.seconds / rest, 4)}


class _Random:
    """Uniform random actions with a fixed skill: the cheapest possible policy."""

    def __init__(self, low: np.ndarray, high: np.ndarray, seed: int) -> None:
        self.low, self.high, self.rng = low, high, np.random.default_rng(seed)

    def act(self, obs: np.ndarray, phase: str, explore: bool) -> np.ndarray:
        return self.rng.uniform(self.low, self.high)

    def current_skill(self) -> int:
        return 0


def bench_env(name: str, episodes: int) -> dict[str, Any]:
    """(a): every random episode on `name` recorded; recorder time against the rest of the loop."""
    env = make_env(name, seed=0)
    layout = ObsLayout.from_observation(env.reset().observation)
    spec = env.action_spec()
    policy = _Random(spec.minimum, spec.maximum, 0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        timed = TimedRecorder(Recorder(directory, RunInfo("random", name, family_of(name), 0),
                                       Schedule(0, 0)))
        start = time.perf_counter()
        for i in range(episodes):
            context = EpisodeContext("target", 0, True, i)
            run_episode(env, policy, layout, context, learn=False, observers=[timed])  # type: ignore[arg-type]
        timed.close()
        wall = time.perf_counter() - start
        out = _summary(timed, wall, directory)
    out["env_ms_per_step"] = round(1e3 * out.pop("rest_s") / max(out["recorded_steps"], 1), 3)
    return out


def compose_run_config(method: str, task: str, overrides: list[str]) -> dict[str, Any]:
    """The resolved run config `python -m slidebench.run` would build (progress bar off)."""
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    with initialize_config_module("slidebench.conf", version_base=None):
        cfg = compose("run", overrides=[f"method={method}", f"task={task}", "progress=false",
                                        *overrides])
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def bench_training(args: argparse.Namespace) -> dict[str, Any]:
    """(b): a short run of the method with every pre-training and evaluation episode recorded."""
    import torch

    from slidebench import methods

    torch.set_num_threads(1)
    cfg = compose_run_config(args.method, args.task, [])
    budget = Budget(pretrain_iters=args.pretrain_iters, target_iters=args.target_iters,
                    eval_every=max(args.target_iters // 2, 1), eval_episodes=args.eval_episodes,
                    checkpoint_every=10**9)
    constructor = methods.get(cfg["method"]["name"])

    def factory(info: Any) -> Any:
        return constructor(info, cfg["method"], 0, "cpu")

    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        recorder = Recorder(directory, RunInfo(args.method, args.task, family_of(args.task), 0),
                            Schedule(budget.pretrain_iters, every=max(budget.pretrain_iters, 1),
                                     window=max(budget.pretrain_iters, 1), per_skill=EVERYTHING))
        timed = TimedRecorder(recorder)
        loop = Loop(factory, args.task, 0, budget,
                    observers=[timed])  # type: ignore[list-item]
        start = time.perf_counter()
        loop.run()
        timed.close()
        wall = time.perf_counter() - start
        out = _summary(timed, wall, directory)
    iterations = budget.pretrain_iters + budget.target_iters
    out["iterations"] = iterations
    out["ms_per_iteration"] = round(1e3 * out.pop("rest_s") / iterations, 3)
    return out


def scale_budgets() -> dict[str, dict[str, int]]:
    """The budgets of conf/scale/*.yaml."""
    folder = Path(__file__).resolve().parents[1] / "conf" / "scale"
    return {p.stem: yaml.safe_load(p.read_text())["budget"] for p in sorted(folder.glob("*.yaml"))}


def recorded_steps(budget: dict[str, int], schedule: Schedule, n_skills: int = 64,
                   episode_steps: int = 20) -> int:
    """Upper bound on the steps the default schedule records in a run with this budget."""
    rounds = budget["target_iters"] // budget["eval_every"] + 1
    evals = rounds * budget["eval_episodes"] * episode_steps
    if schedule.every <= 0 or not budget["pretrain_iters"]:
        return evals
    pretrain_iters = budget["pretrain_iters"]
    windows = (pretrain_iters + schedule.every - 1) // schedule.every
    window = min(schedule.window, schedule.every, pretrain_iters)
    per_window = min(window // episode_steps + 1, schedule.per_skill * n_skills) * episode_steps
    return evals + windows * per_window


def projections(us_per_step: float, ms_per_iteration: float, every: int) -> dict[str, Any]:
    """(c): the default schedule's overhead at each scale, from the measured costs."""
    out = {}
    for name, budget in scale_budgets().items():
        schedule = Schedule(budget["pretrain_iters"], every)
        steps = recorded_steps(budget, schedule)
        iterations = budget["pretrain_iters"] + budget["target_iters"]
        out[name] = {"recorded_steps": steps, "iterations": iterations,
                     "recorded_fraction": round(steps / iterations, 4),
                     "overhead": round(steps * us_per_step * 1e-6
                                       / (iterations * ms_per_iteration * 1e-3), 5)}
    return out


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the recording benchmark, print its table and return the numbers."""
    results: dict[str, Any] = {"envs": {name: bench_env(name, args.episodes) for name in args.envs}}
    if args.method != "none":
        results["training"] = bench_training(args)
    per_step = statistics.mean(r["us_per_recorded_step"] for r in results["envs"].values())
    if "training" in results:
        per_step = results["training"]["us_per_recorded_step"]
        iteration_ms = results["training"]["ms_per_iteration"]
    else:
        iteration_ms = statistics.mean(r["env_ms_per_step"] for r in results["envs"].values())
    every = compose_run_config("slide", "PushEnv-A", [])["record_pretrain_every"] if args.method != "none" \
        else 50_000
    results["projected"] = projections(per_step, iteration_ms, every)
    print(_table(results))
    return results


def _table(results: dict[str, Any]) -> str:
    lines = ["recording benchmark (recorder time is timed apart from the rest of the same loop)",
             f"{'case':36s} {'steps':>6s} {'us/step':>8s} {'capture':>8s} {'write':>7s} "
             f"{'steps/s':>8s} {'B/step':>7s} {'base ms':>8s} {'overhead':>9s}"]
    rows = [(f"every episode, {n} (env only)", r, r["env_ms_per_step"])
            for n, r in results["envs"].items()]
    if "training" in results:
        r = results["training"]
        rows.append(("every episode, training run", r, r["ms_per_iteration"]))
    for label, r, base in rows:
        lines.append(f"{label:36s} {r['recorded_steps']:6d} {r['us_per_recorded_step']:8.1f} "
                     f"{r['capture_us_per_step']:8.1f} {r['write_us_per_step']:7.1f} "
                     f"{r['steps_written_per_s']:8d} {r['bytes_per_step']:7d} {base:8.2f} "
                     f"{100 * r['overhead']:8.2f}%")
    lines.append("default schedule, projected from the measured costs:")
    for name, p in results["projected"].items():
        verdict = "ok" if p["overhead"] <= TARGET_OVERHEAD else "OVER TARGET"
        lines.append(f"  {name:8s} records {p['recorded_steps']:7d} of {p['iterations']:8d} "
                     f"iterations' steps ({100 * p['recorded_fraction']:.1f}%): overhead "
                     f"{100 * p['overhead']:.3f}% ({verdict}, target <= {100 * TARGET_OVERHEAD:.0f}%)")
    return "\n".join(lines)
