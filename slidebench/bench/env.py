"""Environment benchmarks: what our control step, reset and render cost against the raw engine.

`python -m slidebench.bench env` measures, on one compiled model per environment:

(a) control-step throughput of the lean `TabletopEnvironment` with uniform-random actions versus a
    raw MuJoCo loop that replays the env's own physics. Before every env step the state is copied
    into a second MjData (`mj_copyData`); after it, the same chunked schedule is replayed there:
    the controls the task set before each chunk of `task.motion.chunk` substeps (recorded as the
    env's `before_chunk` set them: the hand's command depends on the fingertip's state, so it
    cannot be regenerated apart; the copy is inside the env's timer, against us), then
    `mj_step(m, d2, chunk)`. The raw loop therefore integrates exactly the
    same states (checked: it must end bit-for-bit where the env ended) and the ratio env/raw is
    the cost of everything that is not physics. Stock composer stepping (a per-substep hook and
    observation update) is measured the same way on a task subclass whose `before_substep` /
    `after_substep` hooks move the target and check for table contact at the chunk boundaries,
    so it integrates the same trajectory through composer's default step path.
(b) reset into freshly sampled task parameters (new categories, sizes, goals or racks each time,
    applied in place) versus a full recompile of the same MJCF (`Physics.from_mjcf_model`).
(c) one 256x256 offscreen frame from the overview camera (`physics.render`, which builds a
    fresh scene per call, and a reused `Camera`), with the GL backend named.

Timers wrap only the measured call; ratios are taken side by side in one run, so machine load
shifts both sides alike. Why: PERFORMANCE_NOTES.md asks for fair, same-run comparisons.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.mujoco import Camera

from slidebench.envs.registry import TASKS, family_of, make_env
from slidebench.envs.spec import targets, task_space
from slidebench.envs.tabletop import TabletopTask

DEFAULT_ENVS = ("PushEnv-A", "TidyEnv-A")
TARGET_STEP_RATIO = 0.85     # env throughput / raw MuJoCo throughput, at least
TARGET_RESET_MS = 1.0        # median in-place reset, at most


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `python -m slidebench.bench env`."""
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS),
                        help="target or family names to benchmark (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=200,
                        help="timed control steps per stepping variant (default: %(default)s)")
    parser.add_argument("--resets", type=int, default=200,
                        help="timed resets into sampled parameters (default: %(default)s)")
    parser.add_argument("--recompiles", type=int, default=10,
                        help="timed full recompiles (default: %(default)s)")
    parser.add_argument("--renders", type=int, default=30,
                        help="timed 256x256 frames (default: %(default)s)")
    parser.add_argument("--no-stock", action="store_true",
                        help="skip the stock composer stepping comparison")
    parser.add_argument("--seed", type=int, default=0)


def _stock_environment(name: str, seed: int) -> composer.Environment:
    """The same task on composer's default step path (hooks and observation update per substep).

    The lean environment moves the hand target between chunks of substeps itself; here the task's
    `before_substep` / `after_substep` do that at the same substep indices, so the physics is the
    same and only the stepping machinery differs.
    """
    family = family_of(name)
    params = targets()[name].params if name != family else None

    class StockTask(TASKS[family]):  # type: ignore[valid-type,misc]
        def before_step(self, physics: Any, action: np.ndarray, random_state: Any) -> None:
            super().before_step(physics, action, random_state)
            self._substep = 0

        def before_substep(self, physics: Any, action: np.ndarray, random_state: Any) -> None:
            chunk = self.motion.chunk
            if self._substep % chunk == 0:
                n_chunks = self.motion.substeps // chunk
                self.before_chunk(physics.data.ptr, (self._substep // chunk + 1) / n_chunks)

        def after_substep(self, physics: Any, random_state: Any) -> None:
            self._substep += 1
            if self._substep % self.motion.chunk == 0:
                self.after_chunk(physics.model.ptr, physics.data.ptr)

    task = StockTask(task_space(family), params, seed)
    return composer.Environment(task, random_state=seed, strip_singleton_obs_buffer_dim=True,
                                recompile_mjcf_every_episode=False, legacy_step=False)


def _step_throughput(env: Any, steps: int, seed: int) -> dict[str, float]:
    """Interleaved timing of env steps and of a raw replay of each step's physics."""
    task: TabletopTask = env.task
    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    timestep = env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr     # after reset: the final Physics
    d2 = mujoco.MjData(m)
    chunk = task.motion.chunk
    path: list[np.ndarray] = []
    set_target = task.before_chunk

    def recording(data: mujoco.MjData, fraction: float) -> None:
        set_target(data, fraction)
        path.append(data.ctrl.copy())

    task.before_chunk = recording  # type: ignore[method-assign,assignment]
    env_s = raw_s = 0.0
    max_dev = 0.0
    for _ in range(steps):
        if timestep.last():
            timestep = env.reset()
        action = rng.uniform(spec.minimum, spec.maximum)
        mujoco.mj_copyData(d2, m, d)
        path.clear()
        t0 = time.perf_counter()
        timestep = env.step(action)
        env_s += time.perf_counter() - t0
        if not path:                         # the step was a reset: nothing to replay
            continue
        t0 = time.perf_counter()
        for ctrl in path:
            d2.ctrl[:] = ctrl
            mujoco.mj_step(m, d2, chunk)
        raw_s += time.perf_counter() - t0
        max_dev = max(max_dev, float(np.max(np.abs(d2.qpos - d.qpos))))
    task.before_chunk = set_target  # type: ignore[method-assign]
    return {"env_steps_per_s": steps / env_s, "raw_steps_per_s": steps / raw_s,
            "ratio_env_over_raw": raw_s / env_s, "physics_steps_per_s_raw":
            steps * task.motion.substeps / raw_s, "replay_max_abs_qpos_dev": max_dev}


def _trajectory_gap(name: str, seed: int, steps: int = 20) -> dict[str, float]:
    """Max differences between the lean and the stock environment under the same actions: of the
    physics state (qpos), and of the observations. Stock composer reads `site_xpos` as the last
    substep's mj_step left it (computed before that substep's integration), the lean step
    recomputes kinematics once after the step, so their gripper observations differ by one
    substep of motion while the physics is identical."""
    lean, stock = make_env(name, seed=seed), _stock_environment(name, seed)
    rng = np.random.default_rng(seed)
    a, b = lean.reset(), stock.reset()
    qpos_gap = obs_gap = 0.0
    for _ in range(steps):
        action = rng.uniform(lean.action_spec().minimum, lean.action_spec().maximum)
        a, b = lean.step(action), stock.step(action)
        qpos_gap = max(qpos_gap, float(np.max(np.abs(lean.physics.data.qpos
                                                     - stock.physics.data.qpos))))
        obs_gap = max(obs_gap, max(float(np.max(np.abs(a.observation[k] - b.observation[k])))
                                   for k in a.observation))
        if a.last() or b.last():
            break
    return {"qpos_gap_vs_lean": qpos_gap, "obs_gap_vs_lean": obs_gap}


def _median_ms(fn: Callable[[], Any], n: int, warmup: int = 2) -> tuple[float, float]:
    """Median and 90th-percentile wall time of `fn` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), float(np.percentile(times, 90))


def _reset_timing(family: str, resets: int, recompiles: int, seed: int) -> dict[str, float]:
    env = make_env(family, seed=seed)       # params=None: a fresh uniform draw at every reset
    env.reset()                             # first reset compiles and settles the arm: untimed
    drawn: list[str] = []

    def reset() -> None:
        env.reset()
        drawn.append(repr(sorted(env.task.params.items())))

    reset_ms, reset_p90 = _median_ms(reset, resets)
    root = env.task.root_entity.mjcf_model
    compile_ms, _ = _median_ms(lambda: mjcf.Physics.from_mjcf_model(root), recompiles, warmup=1)
    return {"reset_median_ms": reset_ms, "reset_p90_ms": reset_p90,
            "recompile_median_ms": compile_ms, "recompile_over_reset": compile_ms / reset_ms,
            "distinct_params": float(len(set(drawn)) / len(drawn))}


def _gl_renderer(physics: Any) -> str:
    try:
        from OpenGL import GL

        with physics.contexts.gl.make_current() as ctx:
            return ctx.call(GL.glGetString, GL.GL_RENDERER).decode()
    except Exception as error:  # noqa: BLE001 - only a label for the report
        return f"unknown ({type(error).__name__})"


def _render_timing(name: str, renders: int, seed: int) -> dict[str, Any]:
    env = make_env(name, seed=seed)
    env.reset()
    physics = env.physics
    env.task.pose_arm(physics)
    frame_ms, _ = _median_ms(lambda: physics.render(256, 256, camera_id="overview"), renders)
    camera = Camera(physics, 256, 256, camera_id="overview")
    reused_ms, _ = _median_ms(camera.render, renders)
    return {"render_median_ms": frame_ms, "render_reused_camera_median_ms": reused_ms,
            "gl_backend": os.environ.get("MUJOCO_GL", ""), "gl_renderer": _gl_renderer(physics)}


def bench_env(name: str, *, steps: int = 200, resets: int = 200, recompiles: int = 10,
              renders: int = 30, stock: bool = True, seed: int = 0) -> dict[str, Any]:
    """All measurements for one target or family name (resets use its family)."""
    out: dict[str, Any] = {"step": _step_throughput(make_env(name, seed=seed), steps, seed)}
    if stock:
        stock_step = _step_throughput(_stock_environment(name, seed), steps, seed)
        stock_step.update(_trajectory_gap(name, seed))
        out["stock_step"] = stock_step
    out["reset"] = _reset_timing(family_of(name), resets, recompiles, seed)
    out["render"] = _render_timing(name, renders, seed)
    return out


def _table(results: dict[str, Any]) -> str:
    rows = [("env", "measurement", "value", "target")]
    for name, r in results["envs"].items():
        s = r["step"]
        rows += [(name, "env control steps/s (random actions)", f"{s['env_steps_per_s']:.0f}", ""),
                 (name, "raw MuJoCo replay control steps/s", f"{s['raw_steps_per_s']:.0f}", ""),
                 (name, "ratio env / raw", f"{s['ratio_env_over_raw']:.3f}",
                  f">= {TARGET_STEP_RATIO}"),
                 (name, "replay max |qpos - env qpos|", f"{s['replay_max_abs_qpos_dev']:.1e}", "0")]
        if "stock_step" in r:
            k = r["stock_step"]
            rows += [(name, "stock composer ratio / raw", f"{k['ratio_env_over_raw']:.3f}", ""),
                     (name, "stock vs lean max |qpos gap|", f"{k['qpos_gap_vs_lean']:.1e}", "0"),
                     (name, "stock vs lean max |obs gap| (stale xpos)",
                      f"{k['obs_gap_vs_lean']:.1e}", "")]
        z, g = r["reset"], r["render"]
        rows += [(name, "reset, sampled params (median ms)", f"{z['reset_median_ms']:.3f}",
                  f"<= {TARGET_RESET_MS}"),
                 (name, "reset p90 ms", f"{z['reset_p90_ms']:.3f}", ""),
                 (name, "full recompile (median ms)", f"{z['recompile_median_ms']:.2f}", ""),
                 (name, "render 256x256 physics.render (ms)", f"{g['render_median_ms']:.2f}", ""),
                 (name, "render 256x256 reused Camera (ms)",
                  f"{g['render_reused_camera_median_ms']:.2f}", "")]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    m = results["machine"]
    lines.append(f"machine: {m['cpus']} CPUs, load {m['loadavg_1min']:.2f}, mujoco {m['mujoco']}, "
                 f"GL {results['envs'][next(iter(results['envs']))]['render']['gl_renderer']}; "
                 f"{results['wall_s']:.1f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the env benchmark, print its table and return the numbers (JSON-serialisable)."""
    start = time.perf_counter()
    results: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "loadavg_1min": os.getloadavg()[0],
                    "mujoco": mujoco.__version__},
        "targets": {"ratio_env_over_raw": TARGET_STEP_RATIO, "reset_median_ms": TARGET_RESET_MS},
        "envs": {},
    }
    for name in args.envs:
        results["envs"][name] = bench_env(
            name, steps=args.steps, resets=args.resets, recompiles=args.recompiles,
            renders=args.renders, stock=not args.no_stock, seed=args.seed)
    results["wall_s"] = time.perf_counter() - start
    print(_table(results))
    return results
