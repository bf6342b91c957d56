"""Pushed objects stay on the table (issue 14, item 2).

Before the fix a settled object sent sliding at 1 m/s jumped 8.7-12.6 mm off a flat table (its
friction's damping inflated the normal force, see slidebench/envs/contacts.py), and the PushEnv
oracle had its objects airborne for 150-470 ms per episode, reaching 1.0-1.8 m/s. The issue asks:
lift-off time (touching nothing, clearly above the support) averaging <= 30 ms per oracle
episode and peak object speed <= 1.0 m/s.

Session 18: a full-speed stroke striking a resting object made it hop 7-13 mm at the 5 ms physics
step and come to rest up to 8 cm from where the converged (1 ms) physics puts it; hence 2.5 ms
(tabletop.Motion).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

import slidebench
from slidebench.envs.objects import CATEGORY_SPECS
from slidebench.envs.registry import TASKS
from slidebench.envs.robot import PUSHER_RADIUS
from slidebench.envs.spec import targets, task_space
from slidebench.envs.tabletop import DEFAULT_MOTION, N_SLOTS, Motion, make_environment

CLEARLY_ABOVE = 0.002       # m above the resting height: "clearly above its support"
MAX_AIRBORNE_MS = 30.0      # issue 14: average lift-off time per oracle episode
MAX_SPEED = 1.0             # issue 14: peak object speed, m/s
EPISODES = 40
PUSH_TARGETS = [name for name, t in targets().items() if t.family == "PushEnv"]


@pytest.mark.parametrize("category", ["can", "box", "dish"])
def test_a_sliding_object_stays_on_the_table(category: str) -> None:
    # Regression: 8.7 (can, dish) and 12.6 mm (box) of lift from a 1 m/s slide, 100-165 ms
    # without any contact; measured after the fix: 0.45-0.53 mm.
    params = {"object0_category": category, "object1_category": "none",
              "object2_category": "none", "object0_size": 0.03}
    env = slidebench.make_env("PushEnv", seed=0, params=lambda rng: {
        **slidebench.task_space("PushEnv").sample(rng), **params})
    env.reset()
    task, m, d = env.task, env.physics.model.ptr, env.physics.data.ptr
    adr, dof = task._ids["slot_qpos"][0], task._ids["slot_dof"][0]
    d.qpos[adr:adr + 2] = (0.0, 0.0)
    mujoco.mj_step(m, d, 200)                   # settle at rest first
    rest = float(d.qpos[adr + 2])
    d.qvel[:] = 0.0
    d.qvel[dof] = 1.0
    lift = 0.0
    for _ in range(300):
        mujoco.mj_step(m, d)
        lift = max(lift, float(d.qpos[adr + 2]) - rest)
    assert lift < 0.0015, (category, lift)


@pytest.mark.parametrize("name", PUSH_TARGETS)
def test_oracle_pushes_keep_objects_on_the_table_and_slower_than_1_m_s(name: str) -> None:
    env = slidebench.make_env(name, seed=0)
    task = env.task
    policy = slidebench.oracle(env)
    chunk_s = task.motion.timestep * task.motion.chunk
    airborne_s, peak = 0.0, 0.0
    after_chunk = task.after_chunk

    def watch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        nonlocal airborne_s, peak
        after_chunk(m, d)
        ids = task._ids
        touching = set(d.contact.geom1[:d.ncon]) | set(d.contact.geom2[:d.ncon])
        for i in range(N_SLOTS):
            category = task.params[f"object{i}_category"]
            if category == "none":
                continue
            dof, adr = ids["slot_dof"][i], ids["slot_qpos"][i]
            peak = max(peak, float(np.linalg.norm(d.qvel[dof:dof + 3])))
            height = d.qpos[adr + 2] - CATEGORY_SPECS[category].half_height(
                task.params[f"object{i}_size"])
            if ids["slot_geoms"][i] not in touching and height > CLEARLY_ABOVE:
                airborne_s += chunk_s

    task.after_chunk = watch
    for _ in range(EPISODES):
        ts = env.reset()
        while not ts.last():
            ts = env.step(policy(ts))
    airborne_ms = 1000.0 * airborne_s / EPISODES
    assert airborne_ms <= MAX_AIRBORNE_MS, (name, airborne_ms)
    assert peak <= MAX_SPEED, (name, peak)


# The converged physics the strikes are compared with: 1 ms steps, the same 0.3 s control step.
REFERENCE_MOTION = dataclasses.replace(DEFAULT_MOTION, timestep=0.001, substeps=300, chunk=30)
MAX_HOP = 0.005             # a horizontal strike lifts a resting object < 5 mm (at most 4.0 mm)
MAX_REST_ERROR = 0.015      # and it comes to rest within 1.5 cm of the 1 ms physics


def _strike(category: str, height: float, motion: Motion) -> tuple[float, np.ndarray]:
    """One full-speed stroke (+x, 0.15 m) whose pusher, its lowest point `height` above the table,
    meets a resting PushEnv object of `category` mid-stroke, head-on; then the hand holds still
    for 3 steps. Returns the object's largest rise and where it came to rest (x, y)."""
    params = {**task_space("PushEnv").sample(np.random.default_rng(0)),
              "object0_category": category, "object1_category": "none",
              "object2_category": "none", "object0_size": 0.03}
    env = make_environment(TASKS["PushEnv"](task_space("PushEnv"), params, 0, motion=motion), 0)
    env.reset()
    task, m, d = env.task, env.physics.model.ptr, env.physics.data.ptr
    adr, dof = task._ids["slot_qpos"][0], task._ids["slot_dof"][0]
    d.qpos[adr:adr + 3] = (0.3, 0.3, d.qpos[adr + 2])     # out of the hand's way
    for _ in range(4):
        env.step(task.workspace.to_action(np.array([-0.2, 0.0, height])))
    tip = d.site_xpos[task._ids["tip"]].copy()
    spec = CATEGORY_SPECS[category]
    rest = spec.half_height(0.03)
    d.qpos[adr:adr + 7] = (tip[0] + 0.075 + PUSHER_RADIUS + spec.half_extents(0.03)[0], tip[1],
                           rest, 1.0, 0.0, 0.0, 0.0)
    d.qvel[dof:dof + 6] = 0.0
    mujoco.mj_forward(m, d)
    hop = 0.0
    after_chunk = task.after_chunk

    def watch(m_: mujoco.MjModel, d_: mujoco.MjData) -> None:
        nonlocal hop
        after_chunk(m_, d_)
        hop = max(hop, float(d_.qpos[adr + 2]) - rest)

    task.after_chunk = watch
    for _ in range(4):                  # the stroke, then the hand holds where it ended
        env.step(task.workspace.to_action(tip + (0.15, 0.0, 0.0)))
    return hop, d.qpos[adr:adr + 2].copy()


@pytest.mark.parametrize("category", ["can", "box", "dish"])
@pytest.mark.parametrize("height", [0.006, 0.02])
def test_a_struck_object_slides_as_the_converged_physics_says(category: str, height: float) -> None:
    # At the 5 ms step (and 50 ms friction rows) these strikes hopped 7.0-12.4 mm, and cans and
    # dishes came to rest 4-8 cm from the 1 ms physics' spot; at 2.5 ms they hop 0.6-4.0 mm (the
    # most a box's) and rest within 0.9 cm of it.
    hop, at = _strike(category, height, DEFAULT_MOTION)
    _, reference = _strike(category, height, REFERENCE_MOTION)
    assert hop < MAX_HOP, f"{category} struck at {height} m hopped {hop * 1e3:.1f} mm"
    error = float(np.linalg.norm(at - reference))
    assert error < MAX_REST_ERROR, f"{category} came to rest {error * 100:.1f} cm from the 1 ms physics'"
