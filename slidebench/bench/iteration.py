"""`python -m slidebench.bench iteration`: throughput of a full SLIDE pre-training iteration.

One iteration is one environment step of pre-training with everything SLIDE does around it: the
skill policy acts, SAC takes its update on a fresh batch, and the per-episode discriminator and
generator updates are amortised over the episode's steps. It runs the real loop (`Loop`) on the
config `python -m slidebench.run` builds, past the replay warm-up, so it measures what a run costs.
The method's protocol calls are timed during the run, so the table splits an iteration into acting,
`observe` (replay and the SAC update), `end_episode` (discriminator and generator, amortised over
the episode's steps) and the rest (environment and loop). Side by side in the same process it also
steps the same pre-training environment with uniform random actions, so the table says how much of
an iteration the physics alone takes.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from slidebench.bench.record import compose_run_config
from slidebench.envs.registry import family_of, make_env
from slidebench.loop import Budget, Loop
from slidebench.run import method_factory, setup_torch, validate


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `python -m slidebench.bench iteration`."""
    parser.add_argument("--method", default="slide", help="method config name (default slide)")
    parser.add_argument("--task", default="PushEnv-A", help="target task; pre-training runs on its family")
    parser.add_argument("--iterations", type=int, default=2000, help="timed iterations (default 2000)")
    parser.add_argument("--eager", action="store_true", help="no torch.compile (default: compiled)")
    parser.add_argument("--env-seconds", type=float, default=5.0,
                        help="how long the env-alone comparison steps (default 5)")
    parser.add_argument("overrides", nargs="*", default=[],
                        help="run-config overrides, e.g. method.n_skills=16")


def _config(args: argparse.Namespace) -> dict[str, Any]:
    """The run config of the measured run: warm-up plus timed iterations of pre-training only."""
    resolved = compose_run_config(args.method, args.task, [
        "scale=mini", "record=false", f"compile={str(not args.eager).lower()}", *args.overrides])
    validate(resolved)
    return resolved


class _CallTimer:
    """Wall-clock seconds spent in some of an object's methods, by wrapping them in place."""

    def __init__(self, target: Any, names: tuple[str, ...]) -> None:
        self.seconds = dict.fromkeys(names, 0.0)
        for name in names:
            setattr(target, name, self._timed(name, getattr(target, name)))

    def _timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - start
        return timed

    def reset(self) -> None:
        self.seconds = dict.fromkeys(self.seconds, 0.0)


_PARTS = {"act": "method act", "observe": "method observe (replay, SAC update)",
          "end_episode": "method end_episode (amortised)"}


def _env_steps_per_s(task: str, seconds: float) -> float:
    """Control steps/s of the family's environment under uniform random actions (fresh tasks)."""
    env = make_env(family_of(task), seed=0)
    spec = env.action_spec()
    rng = np.random.default_rng(0)
    timestep, steps, start = env.reset(), 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        timestep = env.reset() if timestep.last() else env.step(
            rng.uniform(spec.minimum, spec.maximum))
        steps += 1
    return steps / (time.perf_counter() - start)


def _update_ms(method: Any, updates: int = 300) -> float | None:
    """Milliseconds of one SAC update alone, on batches of the run's own replay (None for a
    method without a SAC pre-trainer)."""
    trainer = getattr(method, "pretrainer", None)
    if trainer is None:
        return None
    rng = np.random.default_rng(0)
    batches = [trainer.replay.sample(trainer.learner.cfg.batch_size, rng) for _ in range(updates)]
    start = time.perf_counter()
    for batch in batches:
        trainer.learner.update(batch)
    return 1e3 * (time.perf_counter() - start) / updates


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time `--iterations` pre-training iterations after the warm-up; print and return the table."""
    cfg = _config(args)
    setup_torch(cfg)
    warmup = int(cfg["method"]["stage"]["warmup"]) + 200   # past the replay warm-up and compile
    budget = Budget(pretrain_iters=warmup + args.iterations, target_iters=0, eval_every=1,
                    eval_episodes=0, checkpoint_every=10**12)
    loop = Loop(method_factory(cfg), cfg["task"], cfg["seed"], budget)
    if not loop.method.pretrains:
        raise SystemExit(f"--method {args.method} has no pre-training stage to time")
    timer = _CallTimer(loop.method, tuple(_PARTS))
    marks: dict[str, float] = {}
    parts: dict[str, float] = {}
    done = 0

    def progress(steps: int, _metrics: dict[str, float]) -> None:
        nonlocal done
        done += steps
        if "start" not in marks and done >= warmup:
            marks["start"], marks["start_iter"] = time.perf_counter(), done
            timer.reset()
        if done >= budget.pretrain_iters and "end" not in marks:
            marks["end"], marks["end_iter"] = time.perf_counter(), done
            parts.update(timer.seconds)

    loop.run(progress=progress)
    iterations = marks["end_iter"] - marks["start_iter"]
    iters_per_s = iterations / (marks["end"] - marks["start"])
    update_ms = _update_ms(loop.method)
    env_per_s = _env_steps_per_s(cfg["task"], args.env_seconds)
    part_ms = {name: 1e3 * seconds / iterations for name, seconds in parts.items()}
    part_ms["rest"] = 1e3 / iters_per_s - sum(part_ms.values())
    results = {"method": args.method, "task": cfg["task"], "compiled": not args.eager,
               "iterations": int(iterations),
               "iterations_per_s": iters_per_s, "ms_per_iteration": 1e3 / iters_per_s,
               **{f"{name}_ms": ms for name, ms in part_ms.items()},
               "env_steps_per_s": env_per_s, "env_ms_per_step": 1e3 / env_per_s,
               "env_share": iters_per_s / env_per_s, "sac_update_ms": update_ms}
    if update_ms is not None:   # what an iteration cannot go below: its env step and its update
        results["floor_ms"] = 1e3 / env_per_s + update_ms
        results["over_floor"] = results["ms_per_iteration"] / results["floor_ms"]
    print(f"{args.method} pre-training on {family_of(cfg['task'])} "
          f"({'compiled' if results['compiled'] else 'eager'}, 1 thread), "
          f"{results['iterations']} timed iterations after {warmup} warm-up:")
    print(f"  full iteration        {iters_per_s:7.1f} it/s   {1e3 / iters_per_s:6.2f} ms")
    for name, label in {**_PARTS, "rest": "environment and loop"}.items():
        print(f"    {label:<40} {part_ms[name]:6.2f} ms")
    print(f"  env step alone        {env_per_s:7.1f} steps/s {1e3 / env_per_s:6.2f} ms "
          f"(random actions; {100 * results['env_share']:.0f}% of an iteration)")
    if update_ms is not None:
        floor = results["floor_ms"]
        print(f"  SAC update alone      {1e3 / update_ms:7.1f} upd/s   {update_ms:6.2f} ms")
        print(f"  floor: env step + SAC update, each alone: {floor:.2f} ms = at most "
              f"{1e3 / floor:.0f} it/s; the full iteration is {results['over_floor']:.2f}x it")
    return results
