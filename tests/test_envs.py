"""Registry-wide tests of the task families: every name `slidebench.env_names()` lists is covered.

What is checked, and why:
- episodes conform to the specs, step types and discounts follow dm_env's contract, the 20-step
  limit and the table-collision termination (discount 0) hold for every family and target;
- the Gymnasium view passes `check_env` and maps collision/limit to terminated/truncated;
- seeding is exact (same seed and actions -> identical episode) and `params` behaves as documented;
- the parameter space's corners run without MuJoCo warnings, invalid values are refused naming
  the field and its domain;
- the in-place reshape at reset equals a fresh compile of the same geometry (the reason resets
  cost well under a millisecond instead of a recompile), and objects start at rest;
- each target is solvable: the scripted oracle beats a uniform-random policy by a margin.
"""

from __future__ import annotations

import copy
import itertools
import math
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import dm_env
import gymnasium
import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from gymnasium.utils.env_checker import check_env
from hand import hand_set_point

import slidebench
from slidebench.envs import contacts
from slidebench.envs import objects as objs
from slidebench.envs.spec import families, targets, task_space
from slidebench.envs.tabletop import EPISODE_STEPS, N_SLOTS, TABLE_CONTACT_Z

NAMES = slidebench.env_names()
FAMILIES = list(families())
TARGETS = list(targets())


# ----- helpers --------------------------------------------------------------------------------
def family_of(name: str) -> str:
    return name.split("-")[0]


def random_action(env: Any, rng: np.random.Generator, safe: bool = True) -> np.ndarray:
    """A uniform action; `safe` keeps the fingertip target well above the table top (z action
    >= -0.5 is >= 5 cm in both workspaces), so episodes cannot end in a table collision."""
    spec = env.action_spec()
    action = rng.uniform(spec.minimum, spec.maximum)
    if safe:
        action[2] = rng.uniform(-0.5, 1.0)
    return action


def warning_counts(env: Any) -> np.ndarray:
    """MuJoCo's per-kind warning counters (mjData.warning[i].number); reset by mj_resetData."""
    return np.array(env.physics.data.warning.number)


def check_observation(env: Any, obs: dict[str, np.ndarray]) -> None:
    specs = env.observation_spec()
    assert set(obs) == set(specs)
    for key, spec in specs.items():
        spec.validate(obs[key])                  # shape and dtype
        assert obs[key].dtype == np.float64, key
        assert np.all(np.isfinite(obs[key])), key
    params = env.task.params
    gripper_dim = 4 if family_of(env.task.family) == "TidyEnv" else 3
    assert obs["gripper"].shape == (gripper_dim,)
    for i in range(N_SLOTS):
        category = params[f"object{i}_category"]
        row = obs["objects"][i]
        assert obs["object_mask"][i] == float(category != "none")
        if category == "none":
            assert np.all(row == 0.0)
            continue
        one_hot = np.zeros(3)
        one_hot[objs.CATEGORIES.index(category)] = 1.0
        np.testing.assert_array_equal(row[3:6], one_hot)
        assert row[6] == pytest.approx(params[f"object{i}_size"])
        assert row[7] > 0.0                      # mass in kg


def object_contacts(env: Any) -> list[tuple[int, int]]:
    """Geom pairs in contact where both geoms are object slots."""
    m, d = env.physics.model.ptr, env.physics.data.ptr
    slots = {m.geom(f"object{i}/geom").id for i in range(N_SLOTS)}
    return [(int(c.geom1), int(c.geom2)) for c in d.contact[:d.ncon]
            if c.geom1 in slots and c.geom2 in slots]


def gripper_object_contacts(env: Any) -> int:
    m, d = env.physics.model.ptr, env.physics.data.ptr
    slots = {m.geom(f"object{i}/geom").id for i in range(N_SLOTS)}
    robot = {g for g in range(m.ngeom) if m.geom(g).name.startswith("sawyer/")}
    return sum(1 for c in d.contact[:d.ncon]
               if (c.geom1 in slots and c.geom2 in robot) or (c.geom2 in slots and c.geom1 in robot))


def run_episode(env: Any, policy: Callable[[dm_env.TimeStep], np.ndarray]) -> list[dm_env.TimeStep]:
    timesteps = [env.reset()]
    while not timesteps[-1].last():
        timesteps.append(env.step(policy(timesteps[-1])))
    return timesteps


def descend_at_free_spot(env: Any) -> list[dm_env.TimeStep]:
    """Move above a spot outside every object's spawn area and rack, then drive down (z = -1)."""
    workspace = env.task.workspace
    spot = np.array([-0.28, 0.0, 0.2])           # spawn areas end at |x| <= 0.2 + 0.046
    timesteps = [env.reset()]
    above = workspace.to_action(spot)
    down = above.copy()
    down[2] = -1.0
    dim = env.action_spec().shape[0]
    for k in range(EPISODE_STEPS):
        action = above if k < 2 else down
        timesteps.append(env.step(np.append(action, [0.0] * (dim - 3))))
        if timesteps[-1].last():
            break
    return timesteps


# ----- episodes, specs, termination --------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_episodes_follow_the_specs_and_last_exactly_20_steps(name: str) -> None:
    env = slidebench.make_env(name, seed=0)
    rng = np.random.default_rng(0)
    assert env.action_spec().shape == ((4,) if name.startswith("TidyEnv") else (3,))
    for _ in range(3):
        timesteps = run_episode(env, lambda ts: random_action(env, rng))
        first, rest = timesteps[0], timesteps[1:]
        assert first.step_type == dm_env.StepType.FIRST
        assert first.reward is None and first.discount is None
        check_observation(env, first.observation)
        assert len(rest) == EPISODE_STEPS
        for k, ts in enumerate(rest, start=1):
            expected = dm_env.StepType.LAST if k == EPISODE_STEPS else dm_env.StepType.MID
            assert ts.step_type == expected
            assert ts.discount == 1.0            # mid steps and the truncation step
            assert isinstance(ts.reward, float) and math.isfinite(ts.reward)
            check_observation(env, ts.observation)
        assert not np.any(warning_counts(env))


@pytest.mark.parametrize("name", ["TidyEnv", "TidyEnv-A"])
def test_finger_closure_stays_in_its_range_under_random_actions(name: str) -> None:
    # Regression: fingers closed on a rack shelf used to be dragged out of their travel by the
    # hand's weld (fixed by a hard finger limit and low-friction, high-priority rack contacts).
    env = slidebench.make_env(name, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(8):
        for ts in run_episode(env, lambda ts: random_action(env, rng)):
            assert -0.05 <= ts.observation["gripper"][3] <= 1.05, ts.observation["gripper"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.usefixtures("table_in_reach")
def test_table_collision_terminates_with_discount_zero(name: str) -> None:
    env = slidebench.make_env(name, seed=1)
    for _ in range(2):
        timesteps = descend_at_free_spot(env)
        last = timesteps[-1]
        assert last.last() and len(timesteps) - 1 < EPISODE_STEPS
        assert last.discount == 0.0
        assert all(ts.mid() and ts.discount == 1.0 for ts in timesteps[1:-1])
        assert last.observation["gripper"][2] < TABLE_CONTACT_Z + 0.01
        # The step after LAST starts a new episode.
        assert env.step(np.zeros(env.action_spec().shape)).first()


@pytest.mark.parametrize("family", FAMILIES)
def test_the_workspace_floor_keeps_full_downward_actions_off_the_table(family: str) -> None:
    # Issue 15: with the floor 1 cm below the table, z = -1 ended an episode at no cost and SLIDE's
    # skills learned to do it. Now the lowest target is above the table and the force-limited hand
    # does not overshoot into it, even when every action drives down at full stroke.
    env = slidebench.make_env(family, seed=0)
    rng = np.random.default_rng(0)

    def press(_ts: dm_env.TimeStep) -> np.ndarray:
        action = random_action(env, rng, safe=False)
        action[2] = -1.0
        return action

    tip = env.task._ids["tip"]
    for _ in range(6):
        lowest = np.inf
        timesteps = [env.reset()]
        while not timesteps[-1].last():
            timesteps.append(env.step(press(timesteps[-1])))
            lowest = min(lowest, float(env.physics.data.site_xpos[tip, 2]))
        assert len(timesteps) - 1 == EPISODE_STEPS
        assert all(ts.discount == 1.0 for ts in timesteps[1:])
        assert lowest > TABLE_CONTACT_Z


# ----- Gymnasium ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_gymnasium_check_env_passes(name: str) -> None:
    env = gymnasium.make(f"slidebench/{name}-v0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # Positions are unbounded by design; any other checker warning fails the test.
    unexpected = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not unexpected, unexpected
    env.close()


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.usefixtures("table_in_reach")
def test_gymnasium_terminated_and_truncated(family: str) -> None:
    env = gymnasium.make(f"slidebench/{family}-v0")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert set(info["params"]) == set(task_space(family).names)
    rng = np.random.default_rng(0)
    for k in range(1, EPISODE_STEPS + 1):
        action = random_action(env.unwrapped.dm_env, rng).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs)
        assert not terminated
        assert truncated == (k == EPISODE_STEPS)
    env.reset(seed=4)
    workspace = env.unwrapped.dm_env.task.workspace
    above = workspace.to_action(np.array([-0.28, 0.0, 0.2])).astype(np.float32)
    pad = [0.0] * (env.action_space.shape[0] - 3)
    env.step(np.append(above, pad).astype(np.float32))
    down = np.append([above[0], above[1], -1.0], pad).astype(np.float32)
    for _ in range(EPISODE_STEPS - 1):
        _, _, terminated, truncated, _ = env.step(down)
        if terminated or truncated:
            break
    assert terminated and not truncated
    env.close()


# ----- the arm --------------------------------------------------------------------------------
@pytest.mark.parametrize("family", FAMILIES)
def test_the_posed_arm_holds_the_hand_and_changes_nothing_else(family: str) -> None:
    # The arm is posed for renders and recordings only (robot.ArmPoser): posing it every step must
    # leave every other coordinate bit for bit where an unposed run has it, and the flange must
    # sit on the hand.
    def run(pose: bool) -> tuple[list[np.ndarray], float]:
        env = slidebench.make_env(family, seed=3)
        rng = np.random.default_rng(5)
        states, worst = [], 0.0
        for _ in range(2):
            ts = env.reset()
            while not ts.last():
                ts = env.step(random_action(env, rng, safe=False))
                d = env.physics.data.ptr
                if pose:
                    env.task.pose_arm(env.physics)
                    hand = env.physics.bind(env.task.robot.hand)
                    flange = env.physics.bind(env.task.robot.flange)
                    worst = max(worst, float(np.linalg.norm(flange.xpos - hand.xpos)))
                m = env.physics.model.ptr
                arm = env.task._ids["arm_qpos"]
                dofs = [m.jnt_dofadr[j] for j in env.physics.bind(env.task.robot.joints).element_id]
                states.append(np.concatenate([np.delete(d.qpos, arm), np.delete(d.qvel, dofs),
                                              d.act]))
        return states, worst

    plain, _ = run(False)
    posed, worst = run(True)
    for a, b in zip(plain, posed, strict=True):
        np.testing.assert_array_equal(a, b)
    assert worst < 0.01


# ----- seeding -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_episode_different_seed_different_episode(name: str) -> None:
    def record(seed: int) -> list[tuple[dict[str, np.ndarray], float | None]]:
        env = slidebench.make_env(name, seed=seed)
        rng = np.random.default_rng(123)            # the same action sequence for every env
        out = []
        for _ in range(2):
            ts = env.reset()
            out.append((ts.observation, ts.reward))
            while not ts.last():
                ts = env.step(random_action(env, rng))
                out.append((ts.observation, ts.reward))
        return out

    a, b, c = record(7), record(7), record(8)
    assert len(a) == len(b)
    for (obs_a, r_a), (obs_b, r_b) in zip(a, b, strict=True):
        assert r_a == r_b
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
    # Different seeds: different initial placements (and parameters for a family).
    assert not np.array_equal(a[0][0]["objects"], c[0][0]["objects"])


# ----- params ------------------------------------------------------------------------------------
@pytest.mark.parametrize("family", FAMILIES)
def test_params_dict_callable_and_none(family: str) -> None:
    space = task_space(family)
    fixed = space.sample(np.random.default_rng(5))
    env = slidebench.make_env(family, seed=0, params=fixed)
    for _ in range(3):
        env.reset()
        assert env.task.params == space.validate(fixed)

    calls: list[Any] = []
    outputs: list[dict[str, Any]] = []

    def generator(rng: np.random.Generator) -> dict[str, Any]:
        calls.append(rng)
        out = space.sample(rng)
        name = next(p.name for p in space.parameters if p.kind == "continuous")
        out[name] = np.float32(out[name])          # non-canonical types are normalised
        outputs.append(out)
        return out

    env = slidebench.make_env(family, seed=0, params=generator)
    for _ in range(3):
        ts = env.reset()
        assert isinstance(calls[-1], np.random.Generator)
        assert env.task.params == space.validate(outputs[-1])
        check_observation(env, ts.observation)
    assert len(calls) == 3

    env = slidebench.make_env(family, seed=0)      # None: a uniform draw per reset
    drawn = []
    for _ in range(4):
        env.reset()
        assert space.validate(env.task.params) == env.task.params
        drawn.append(repr(sorted(env.task.params.items())))
    assert len(set(drawn)) == 4

    env = slidebench.make_env(family, seed=0, params=lambda rng: {"nonsense": 1})
    with pytest.raises(ValueError, match="nonsense"):
        env.reset()
    with pytest.raises(ValueError, match="dict"):
        slidebench.make_env(family, params=[1, 2, 3])  # type: ignore[arg-type]


@pytest.mark.parametrize("name", TARGETS)
def test_target_params_are_fixed_and_refuse_overrides(name: str) -> None:
    env = slidebench.make_env(name, seed=0)
    env.reset()
    assert env.task.params == targets()[name].params
    env.reset()
    assert env.task.params == targets()[name].params
    with pytest.raises(ValueError, match=name):
        slidebench.make_env(name, params=dict(targets()[name].params))
    with pytest.raises(ValueError, match=name):
        slidebench.make_env(name, params=lambda rng: dict(targets()[name].params))


def test_unknown_env_name_lists_valid_names() -> None:
    with pytest.raises(ValueError) as error:
        slidebench.make_env("PushEnv-Z")
    message = str(error.value)
    assert "PushEnv-Z" in message
    assert all(name in message for name in NAMES)


# ----- parameter fuzz ----------------------------------------------------------------------------
def corners(family: str) -> list[dict[str, Any]]:
    """Every combination of object categories at all-low and all-high continuous values (other
    categoricals cycle through their choices), plus corners with each value independently at an
    end of its range."""
    space = task_space(family)
    categorical = [p for p in space.parameters if p.kind == "categorical"]
    objects_ = [p for p in categorical if p.name.startswith("object")]
    others = [p for p in categorical if not p.name.startswith("object")]
    continuous = [p for p in space.parameters if p.kind == "continuous"]
    out = []
    for k, combo in enumerate(itertools.product(*(p.choices for p in objects_))):
        for end in ("low", "high"):
            params = dict(zip((p.name for p in objects_), combo, strict=True))
            for j, p in enumerate(others):
                params[p.name] = p.choices[(k // (j + 1) + j) % len(p.choices)]
            params.update({p.name: getattr(p, end) for p in continuous})
            out.append(params)
    rng = np.random.default_rng(0)
    for _ in range(16):
        params = space.sample(rng)
        params.update({p.name: p.low if rng.random() < 0.5 else p.high for p in continuous})
        out.append(params)
    for p in categorical:                        # every choice appears in the corner set
        assert {c[p.name] for c in out} == set(p.choices)
    return out


@pytest.mark.parametrize("family", FAMILIES)
def test_corners_of_the_space_run_without_mujoco_warnings(family: str) -> None:
    corner_list = corners(family)
    source: Iterator[dict[str, Any]] = iter(corner_list)
    env = slidebench.make_env(family, seed=0, params=lambda rng: next(source))
    rng = np.random.default_rng(0)
    workspace = env.task.workspace
    dim = env.action_spec().shape[0]
    for params in corner_list:
        ts = env.reset()
        assert env.task.params == task_space(family).validate(params)
        check_observation(env, ts.observation)
        assert not object_contacts(env)
        assert not np.any(warning_counts(env))
        # Touch object 0: above it, down beside it, then sweep through it; then a random step.
        obj = ts.observation["objects"][0, :3]
        side = obj + np.array([-0.08, 0.0, 0.0])
        for target in (np.array([side[0], side[1], 0.15]), np.array([side[0], side[1], 0.015]),
                       np.array([obj[0] + 0.08, obj[1], 0.015])):
            ts = env.step(np.append(workspace.to_action(target), [1.0] * (dim - 3)))
            check_observation(env, ts.observation)
            assert not np.any(warning_counts(env)), (params, warning_counts(env))
        ts = env.step(random_action(env, rng))
        check_observation(env, ts.observation)
        assert not np.any(warning_counts(env)), (params, warning_counts(env))


def invalid_values(parameter: Any) -> list[Any]:
    if parameter.kind == "categorical":
        return ["not-a-choice", 1, None, True, float("nan")]
    span = parameter.high - parameter.low
    return [parameter.low - span, parameter.high + span, float("nan"), float("inf"), True, "0.03",
            None, [parameter.low]]


@pytest.mark.parametrize("family", FAMILIES)
def test_invalid_params_are_refused_naming_field_and_domain(family: str) -> None:
    space = task_space(family)
    valid = space.sample(np.random.default_rng(0))
    for parameter in space.parameters:
        domain = ([repr(c) for c in parameter.choices] if parameter.kind == "categorical"
                  else [str(parameter.low), str(parameter.high)])
        for value in invalid_values(parameter):
            params = {**valid, parameter.name: value}
            for attempt in (space.validate, lambda p: slidebench.make_env(family, params=p)):
                with pytest.raises(ValueError) as error:
                    attempt(params)
                message = str(error.value)
                assert parameter.name in message and all(d in message for d in domain), message
        missing = {k: v for k, v in valid.items() if k != parameter.name}
        with pytest.raises(ValueError) as error:
            space.validate(missing)
        message = str(error.value)
        assert parameter.name in message and all(d in message for d in domain), message
    for key in ("object3_category", 7):
        with pytest.raises(ValueError) as error:
            slidebench.make_env(family, params={**valid, key: "can"})
        message = str(error.value)
        assert repr(key) in message and all(n in message for n in space.names), message
    # A slot that must hold an object cannot be empty.
    with pytest.raises(ValueError, match="object0_category"):
        space.validate({**valid, "object0_category": "none"})


# ----- reset: in-place reshape equals a fresh compile --------------------------------------------
def fresh_compile(twin: Any, env: Any) -> mujoco.MjModel:
    """Compile `twin`'s MJCF with `env`'s current episode geometry written into its elements.

    Object slots get their category's MJCF type, size, density, friction and colours from the
    category table (the source of truth), so mass, inertia and bounding volumes come from
    MuJoCo's compiler; racks and markers get the positions and sizes `env` applied.
    """
    root = twin.task.root_entity.mjcf_model
    m = env.physics.model.ptr
    params = env.task.params
    for i in range(N_SLOTS):
        category = params[f"object{i}_category"]
        spec = objs.CATEGORY_SPECS["box" if category == "none" else category]
        geom = root.find("geom", f"object{i}/geom")
        is_box = spec.geom_type == mujoco.mjtGeom.mjGEOM_BOX
        size = spec.half_extents(params[f"object{i}_size"])
        geom.type = "box" if is_box else "cylinder"
        geom.size = size if is_box else size[:2]
        geom.density = spec.density
        geom.friction = (spec.friction, *geom.friction[1:])
        geom.rgba = objs.CATEGORY_RGBA[category] if category != "none" else (0, 0, 0, 0)
        geom.contype = geom.conaffinity = int(category != "none")
        root.find("body", f"object{i}/body").gravcomp = float(category == "none")
    for category in objs.CATEGORIES:
        marker = root.find("body", f"{category}_marker").find_all("geom")[0]
        marker.size = m.geom_size[m.body_geomadr[m.body(f"{category}_marker").id], :2]
    for body in range(m.nbody):
        name = m.body(body).name
        if name.startswith("rack"):
            root.find("body", name).pos = m.body_pos[body]
            root.find("geom", name).size = m.geom_size[m.body_geomadr[body]]
    for pair in root.contact.pair:              # explicit pairs mix their geoms' frictions
        _, friction = contacts.mix(*contacts.geom_attributes(pair.geom1),
                                   *contacts.geom_attributes(pair.geom2))
        pair.friction = friction
    return mjcf.Physics.from_mjcf_model(root).model.ptr


def compare_models(m: mujoco.MjModel, f: mujoco.MjModel, params: dict[str, Any]) -> None:
    close = {"rtol": 1e-6, "atol": 1e-9}
    for field in ("geom_type", "geom_size", "geom_aabb", "geom_rbound", "geom_friction",
                  "geom_contype", "geom_conaffinity", "geom_rgba", "dof_invweight0", "dof_M0",
                  "pair_friction", "pair_dim"):
        np.testing.assert_allclose(getattr(m, field), getattr(f, field), err_msg=field, **close)
    # Bodies that move: mass properties enter the dynamics. (Static racks and mocap markers have
    # a compiled mass too, but it never enters the dynamics and reshape leaves it alone.)
    moving = [b for b in range(m.nbody) if m.body_weldid[b] != 0 and m.body_mocapid[b] < 0]
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_invweight0",
                  "body_gravcomp"):
        np.testing.assert_allclose(getattr(m, field)[moving], getattr(f, field)[moving],
                                   err_msg=field, **close)
    np.testing.assert_allclose(m.body_subtreemass[moving], f.body_subtreemass[moving], **close)
    assert m.stat.meaninertia == pytest.approx(f.stat.meaninertia, rel=1e-6)
    for i in range(N_SLOTS):                    # collision bounding volumes of visible slots
        if params[f"object{i}_category"] != "none":
            body = m.geom_bodyid[m.geom(f"object{i}/geom").id]
            np.testing.assert_allclose(m.bvh_aabb[m.body_bvhadr[body]],
                                       f.bvh_aabb[f.body_bvhadr[body]], **close)
    for body in range(m.nbody):                 # racks
        if m.body(body).name.startswith("rack"):
            np.testing.assert_allclose(m.bvh_aabb[m.body_bvhadr[body]],
                                       f.bvh_aabb[f.body_bvhadr[body]], **close)


def push_path(env: Any, obs: dict[str, np.ndarray]) -> list[np.ndarray]:
    """The hand controller's set points, as fingertip offsets from home (one per 25 ms of simulated
    time): beside object 0, down, through it."""
    obj = obs["objects"][0, :3]
    u = -obj[:2] / max(np.linalg.norm(obj[:2]), 1e-6)
    start = np.array([*(obj[:2] - 0.07 * u), 0.012])
    home = np.asarray(env.task.home)
    path = [home + (np.array([*start[:2], 0.1]) - home) * s for s in np.linspace(0, 1, 24)]
    path += [np.array([*start[:2], z]) for z in np.linspace(0.1, 0.012, 12)]
    path += [start + np.array([*(0.15 * u), 0.0]) * s for s in np.linspace(0, 1, 24)]
    return [p - home for p in path]



def rollout(m: mujoco.MjModel, state: np.ndarray, path: list[np.ndarray]) -> np.ndarray:
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    out = []
    for target in path:
        hand_set_point(m, d, target)
        mujoco.mj_step(m, d, max(1, round(0.025 / m.opt.timestep)))
        out.append(d.qpos.copy())
    return np.array(out)


# Fields the compiler derives from the edited geometry that the in-place path recomputes with
# different rounding (checked above to 1e-6), plus cosmetic ones: the compiled mass of mocap markers
# and static racks (it never enters the dynamics) and fixed cameras' cam_poscom0.
ROUNDING_LEVEL_FIELDS = ("body_mass", "body_inertia", "body_invweight0", "body_subtreemass",
                         "dof_invweight0", "dof_M0", "cam_poscom0")


@pytest.mark.parametrize("family", FAMILIES)
def test_in_place_reset_matches_a_fresh_compile(family: str) -> None:
    space = task_space(family)
    rng = np.random.default_rng(11)
    chosen = [space.sample(rng) for _ in range(3)]
    chosen += [corners(family)[k] for k in (0, 1, 47, 94)]   # empty slots, low and high ends
    source = iter(chosen)
    env = slidebench.make_env(family, seed=2, params=lambda _: next(source))
    twin = slidebench.make_env(family, seed=2)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    for params in chosen:
        ts = env.reset()
        assert env.task.params == space.validate(params)
        m, d = env.physics.model.ptr, env.physics.data.ptr
        fresh = fresh_compile(twin, env)
        compare_models(m, fresh, env.task.params)
        state = np.empty(mujoco.mj_stateSize(m, kind))
        mujoco.mj_getState(m, d, state, kind)
        path = push_path(env, ts.observation)
        theirs = rollout(fresh, state, path)
        # Nothing outside the listed fields differs: with those numbers taken from the compile,
        # the in-place model simulates bit for bit like it.
        patched = copy.deepcopy(m)
        for field in ROUNDING_LEVEL_FIELDS:
            getattr(patched, field)[:] = getattr(fresh, field)
        patched.stat.meaninertia = fresh.stat.meaninertia
        np.testing.assert_array_equal(rollout(patched, state, path), theirs)
        # As is, the two agree to the solver's tolerance on the approach (arm only, 36 waypoints).
        # The push amplifies rounding-level differences chaotically through contact (measured:
        # 1e-6 -> 1-5 cm over the 0.6 s push for cans, and for a box pushed near its corner with
        # 10 ms steps), so there only the pushed object's end position is compared, loosely.
        ours = rollout(m, state, path)
        np.testing.assert_allclose(ours[:36], theirs[:36], rtol=0, atol=1e-5)
        adr = m.jnt_qposadr[m.body_jntadr[m.body("object0/body").id]]
        np.testing.assert_allclose(ours[-1, adr:adr + 3], theirs[-1, adr:adr + 3], atol=0.03)


@pytest.mark.parametrize("name", NAMES)
def test_objects_start_at_rest_on_the_table_apart(name: str) -> None:
    env = slidebench.make_env(name, seed=4)
    hold = env.task.workspace.to_action(np.asarray(env.task.home))
    dim = env.action_spec().shape[0]
    for _ in range(5):
        ts = env.reset()
        d = env.physics.data.ptr
        assert not object_contacts(env)
        assert gripper_object_contacts(env) == 0
        assert not np.any(d.qvel)
        start = ts.observation["objects"].copy()
        for i in range(N_SLOTS):
            category = env.task.params[f"object{i}_category"]
            if category == "none":
                continue
            half_height = objs.CATEGORY_SPECS[category].half_height(env.task.params[f"object{i}_size"])
            assert start[i, 2] == pytest.approx(half_height, abs=1e-9)
            assert abs(start[i, 0]) < 0.45 and abs(start[i, 1]) < 0.5
        ts = env.step(np.append(hold, [0.0] * (dim - 3)))
        moved = np.abs(ts.observation["objects"][:, :3] - start[:, :3]).max()
        assert moved < 1e-3, moved                # at rest: one held step moves nothing


# ----- oracle vs random --------------------------------------------------------------------------
# Thresholds on the oracle's mean return (8 episodes, seed 0) and on its margin over a uniform-
# random policy (5 episodes). Measured over 8 seeds x 8 episodes on this code: PushEnv-A 2.3-3.0,
# PushEnv-B 0.9-1.2, PushEnv-C 1.5-2.7, TidyEnv-A 1.5-1.9, TidyEnv-B 1.0, TidyEnv-C 1.5-2.0;
# random -0.11..0.04 on PushEnv, 0 on TidyEnv. The thresholds leave about a third of the lowest
# measured mean as margin.
ORACLE_MIN_MEAN = {"PushEnv-A": 1.5, "PushEnv-B": 0.6, "PushEnv-C": 1.0,
                   "TidyEnv-A": 1.0, "TidyEnv-B": 0.7, "TidyEnv-C": 1.0}
ORACLE_MIN_MARGIN = 0.5


@pytest.mark.parametrize("name", TARGETS)
def test_oracle_solves_targets_clearly_better_than_random(name: str) -> None:
    assert name in ORACLE_MIN_MEAN, f"state an oracle threshold for the new target {name}"
    env = slidebench.make_env(name, seed=0)
    policy = slidebench.oracle(env)
    oracle_returns = [sum(ts.reward for ts in run_episode(env, policy)[1:]) for _ in range(8)]
    rng = np.random.default_rng(0)
    random_returns = [sum(ts.reward for ts in run_episode(
        env, lambda ts: random_action(env, rng, safe=False))[1:]) for _ in range(5)]
    oracle_mean, random_mean = float(np.mean(oracle_returns)), float(np.mean(random_returns))
    assert oracle_mean >= ORACLE_MIN_MEAN[name], (oracle_returns, random_returns)
    assert oracle_mean - random_mean >= ORACLE_MIN_MARGIN, (oracle_returns, random_returns)


class _GoalsAtTheCentre:
    """A PushEnv task seen through a goal-blind belief: every goal at the centre of the goal
    range (the point nearest, on average, to a goal drawn uniformly from it)."""

    def __init__(self, task: Any) -> None:
        self._task = task

    def __getattr__(self, name: str) -> Any:
        return getattr(self._task, name)

    def goals(self, params: Any = None) -> dict[str, tuple[np.ndarray, float]]:
        space = slidebench.task_space("PushEnv")
        return {c: (np.array([(space[f"{c}_goal_{axis}"].low + space[f"{c}_goal_{axis}"].high) / 2
                              for axis in "xy"]), r)
                for c, (_, r) in self._task.goals(params).items()}


def test_pushenv_pays_a_goal_blind_pusher_on_average() -> None:
    # Whether a skill that cannot see the goal has anything to learn before g concentrates its
    # goals: on tasks drawn from Uniform(W), the oracle pushing every object towards the goal
    # range's centre earned +0.73 per episode (80 episodes, se 0.055; the true oracle 1.65,
    # random actions -0.05). So avoiding the objects, which SLIDE's K = 64 skills learn, is a
    # local optimum of the reward, not its optimum.
    from slidebench.envs.push import PushOracle

    env = slidebench.make_env("PushEnv", seed=0)
    policy = PushOracle(_GoalsAtTheCentre(env.task))
    returns = [sum(ts.reward for ts in run_episode(env, policy)[1:]) for _ in range(24)]
    assert float(np.mean(returns)) >= 0.3, returns
    assert float(np.mean(np.array(returns) > 0)) >= 0.75, returns


SPEC_EDITS = [
    (("low: 0.02, high: 0.035", "low: 0.02, hihg: 0.035", 1),
     r"tasks/push_env.yaml: parameter 3 'object0_size': unknown key\(s\) 'hihg'; allowed: name"),
    (("choices: [can, box, dish], ", "", 1), r"parameter 0 'object0_category': missing key\(s\) choices"),
    (("low: 0.02, high: 0.035", "low: abc, high: 0.035", 1), r"parameter 3 'object0_size': low: got 'abc'"),
    (("name: object1_size", "name: object0_size", 1), "parameter name.*'object0_size' given twice"),
    (("unit: m, meaning", "unit: m, defualt: 1, meaning", 1), r"unknown key\(s\) 'defualt'"),
    (("family: PushEnv\n", "family: PushEnv\nfamily: PushEnv\n", 1), "key 'family' given twice"),
    (("object0_size: 0.03", "object0_size: 0.5", 1),
     r"target 'PushEnv-A': task parameter 'object0_size': got 0.5, expected a number in \[0.02"),
    (("    params: {object0_category: can", "    parms: {object0_category: can", 1),
     r"target 'PushEnv-A': unknown key\(s\) 'parms'"),
]


@pytest.mark.parametrize("edit, message", SPEC_EDITS)
def test_a_malformed_task_spec_is_one_error_naming_the_file_and_field(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, edit: tuple[str, str, int], message: str) -> None:
    """A hand-edited tasks/*.yaml fails with the file and the parameter or target named, not a
    KeyError from deep inside the loader."""
    from slidebench.envs import spec

    old, new, count = edit
    text = (spec.tasks_dir() / "push_env.yaml").read_text()
    assert old in text
    (tmp_path / "push_env.yaml").write_text(text.replace(old, new, count))
    monkeypatch.setattr(spec, "tasks_dir", lambda: tmp_path)
    spec._load.cache_clear()
    try:
        with pytest.raises(ValueError, match=message):
            spec.task_space("PushEnv")
    finally:
        spec._load.cache_clear()
