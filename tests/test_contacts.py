"""The arm cannot push anything through static geometry (issue 14, item 1).

Adversarial actions (uniform-random, full downward strokes with closed fingers, closed fingers
driven into, onto and under every shelf) on both families: after every physics chunk no contact
penetrates more than 5 mm, and no gripper geom or object centre ends on the far side of the table
top or of a shelf it was above or below. Before the fix (an unbounded weld, default contact
softness, 10 ms steps) the same policies reached 42 mm (PushEnv strokes) and 37 mm (TidyEnv
shelves), and grippers and boxes crossed shelves; with the force-limited hand (robot.py) the
deepest of 20 episodes per policy is 3.5 mm (PushEnv) and 3.6 mm (TidyEnv).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

import slidebench

MAX_PENETRATION = 0.005     # issue 14: "no contact penetrates more than 5 mm at any physics chunk"
EPISODES = 8


def _policies(env, rng: np.random.Generator) -> dict[str, Callable]:
    spec = env.action_spec()
    ws = env.task.workspace
    fingers = spec.shape[0] == 4

    def uniform(_ts):
        return rng.uniform(spec.minimum, spec.maximum)

    def strokes(_ts):
        a = rng.uniform(spec.minimum, spec.maximum)
        a[2] = -1.0 if rng.random() < 0.6 else 1.0
        if fingers:
            a[3] = 1.0
        return a

    out = {"uniform": uniform, "strokes": strokes}
    if fingers:
        count = [0]

        def shelves(_ts):
            count[0] += 1
            k = count[0]
            rack = env.task.rack_geometry()[(k // 10) % 2]
            phase = k % 10
            x = rack["x"] + rng.uniform(-rack["half_length"], rack["half_length"])
            y = rack["y"] + rng.uniform(-0.06, 0.06)
            if phase < 3:                   # in low from the centre side, then up into the shelf
                z = 0.02 if phase < 2 else 0.35
                if phase == 0:
                    y = rack["y"] - np.sign(rack["y"]) * 0.12
            elif phase < 6:                 # above the shelf, then down through it
                z = rack["height"] + 0.15 if phase == 3 else -0.01
            else:
                z = -0.01
            a = np.append(ws.to_action(np.array([x, y, z])), 1.0)
            if phase >= 8:
                a[:3] = rng.uniform(-1.0, 1.0, 3)
                a[2] = -1.0
            return a

        out["shelves"] = shelves
    return out


class _Watch:
    """Wraps the task's after_chunk: the deepest contact and every crossing of a slab."""

    def __init__(self, env) -> None:
        self.task = env.task
        m = env.physics.model.ptr
        self.floor = m.geom("floor").id
        self.slabs = [m.geom("table_top").id] + [g for g in range(m.ngeom)
                                                  if m.geom(g).name.endswith("_plate")]
        robot = [g for g in range(m.ngeom)
                 if m.geom(g).name.startswith("sawyer/") and m.geom_contype[g]]
        self.movers = robot + [m.geom(f"object{i}/geom").id for i in range(3)]
        self.deepest = 0.0
        self.crossings: list[str] = []
        self.side: dict[tuple[int, int], float] = {}
        self._orig = self.task.after_chunk
        self.task.after_chunk = self

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        self._orig(m, d)
        for c in d.contact[:d.ncon]:
            if self.floor not in (c.geom1, c.geom2) and c.exclude == 0:
                self.deepest = max(self.deepest, -c.dist)
        for g in self.movers:
            if not m.geom_contype[g]:
                continue
            p = d.geom_xpos[g]
            for s in self.slabs:
                c, h = d.geom_xpos[s], m.geom_size[s]
                inside = abs(p[0] - c[0]) < h[0] and abs(p[1] - c[1]) < h[1]
                side = float(np.sign(p[2] - c[2]))
                before = self.side.get((g, s))
                if inside and before is not None and before != side:
                    self.crossings.append(f"{m.geom(g).name} through {m.geom(s).name}")
                self.side[(g, s)] = side if inside else None  # type: ignore[assignment]


@pytest.mark.parametrize("name", ["PushEnv", "TidyEnv"])
def test_adversarial_actions_penetrate_nothing_deeper_than_5mm(name: str) -> None:
    env = slidebench.make_env(name, seed=0)
    env.reset()
    watch = _Watch(env)
    rng = np.random.default_rng(0)
    for policy_name in _policies(env, rng):
        for _ in range(EPISODES):
            policy = _policies(env, rng)[policy_name]
            ts = env.reset()
            watch.side.clear()
            while not ts.last():
                ts = env.step(policy(ts))
    assert not watch.crossings, watch.crossings[:5]
    assert watch.deepest <= MAX_PENETRATION, f"deepest contact {watch.deepest * 1e3:.1f} mm"


# An object resting on the table that moves farther than this in one control step was thrown: the
# hand travels at most 0.15 m per step (at most 0.79 m/s), a pushed object slides a few cm beyond
# it, and a can rolling on its side or an object falling off the edge moves < 0.25 m sideways.
THROWN = 0.3
SWEEP_EPISODES = 300


def _sweep(env, rng: np.random.Generator) -> np.ndarray:
    """A stroke low (0-8 cm) and fast through or past a random object, or a random action."""
    obs = env.task.observation(env.physics)
    objects = obs["objects"][obs["object_mask"] > 0, :3]
    tip = obs["gripper"]
    aim = objects[rng.integers(len(objects)), :2]
    aim = aim + (aim - tip[:2]) * rng.uniform(0, 2) + rng.normal(0, 0.05, 2)
    action = env.task.workspace.to_action(np.array([*aim, rng.uniform(0.0, 0.08)]))
    if rng.random() < 0.3:
        action = np.clip(rng.normal(0, 1.5, 3), -1, 1)
    if env.action_spec().shape[0] == 4:
        action = np.append(action, rng.random())
    return action


@pytest.mark.slow
@pytest.mark.parametrize("name", ["PushEnv-A", "TidyEnv-A"])
def test_fast_low_sweeps_throw_no_object_off_the_table(name: str) -> None:
    """Session 17: before the round pusher and the hard-plastic base (robot.py), these sweeps
    threw an object off the table (up to 5 m/s) in about 1 % of PushEnv-A episodes: a box pad's
    corner catching a rim, or a box friction-locked under the gripper base."""
    env = slidebench.make_env(name, seed=0)
    rng = np.random.default_rng(0)
    thrown = []
    for episode in range(SWEEP_EPISODES):
        ts = env.reset()
        before = env.task.object_positions(env.physics).copy()
        while not ts.last():
            ts = env.step(_sweep(env, rng))
            after = env.task.object_positions(env.physics).copy()
            resting = ((before[:, 2] > -0.01) & (np.abs(before[:, 0]) < 0.45)
                       & (np.abs(before[:, 1]) < 0.5) & (ts.observation["object_mask"] > 0))
            moved = np.linalg.norm(after[:, :2] - before[:, :2], axis=1)
            thrown += [(episode, k, before[k].round(3).tolist(), after[k].round(3).tolist())
                       for k in np.flatnonzero(resting & (moved > THROWN))]
            before = after
    assert not thrown, f"{len(thrown)} objects thrown, e.g. (episode, slot, from, to) {thrown[:3]}"
