"""Physics and reward defects of the task families (issue 14), each with the test that found it.

- a table collision in a chunk's last substep ends the episode at that control step;
- resets never start an object inside a present category's goal, absent categories' goals
  neither block spawns nor show markers, and an unplaceable parameter set is one clear error.
"""

from __future__ import annotations

import numpy as np
import pytest
from hand import hand_set_point

import slidebench
from slidebench.envs.tabletop import N_SLOTS, TABLE_CONTACT_Z


@pytest.mark.usefixtures("table_in_reach")
@pytest.mark.parametrize("name", ["PushEnv", "TidyEnv"])
def test_a_step_that_ends_on_the_table_terminates_there(name: str) -> None:
    # Regression: the check read the fingertip before the last substep's kinematics, so a
    # collision in that substep ended the episode a step late or was never seen.
    env = slidebench.make_env(name, seed=3)
    rng = np.random.default_rng(3)
    low = 0
    for _ in range(30):
        ts = env.reset()
        while not ts.last():
            action = rng.uniform(env.action_spec().minimum, env.action_spec().maximum)
            action[2] = rng.uniform(-1.0, -0.85)          # aimed at or just above the table
            ts = env.step(action)
            if ts.observation["gripper"][2] < TABLE_CONTACT_Z:
                low += 1
                assert ts.last() and ts.discount == 0.0
    assert low > 0


def test_absent_categories_neither_block_spawns_nor_show_markers() -> None:
    env = slidebench.make_env("PushEnv-B", seed=0)     # one box; can and dish goals at the centre
    near_centre = 0
    for _ in range(200):
        ts = env.reset()
        near_centre += np.linalg.norm(ts.observation["objects"][0, :2]) < 0.1
        m, d = env.physics.model.ptr, env.physics.data.ptr
        for category in ("can", "dish"):
            assert d.mocap_pos[m.body_mocapid[m.body(f"{category}_marker").id], 2] < 0
        box = d.mocap_pos[m.body_mocapid[m.body("box_marker").id]]
        assert box[2] > 0
    assert near_centre > 0


def test_no_object_starts_inside_a_present_goal() -> None:
    env = slidebench.make_env("PushEnv", seed=0)
    for _ in range(300):
        ts = env.reset()
        goals = env.task.goals()
        for i in range(N_SLOTS):
            category = env.task.params[f"object{i}_category"]
            if category == "none":
                continue
            for other, (centre, radius) in goals.items():
                if other in env.task.present_categories():
                    assert np.linalg.norm(ts.observation["objects"][i, :2] - centre) > radius


def test_an_unplaceable_parameter_set_is_one_error_naming_the_parameters() -> None:
    env = slidebench.make_env("PushEnv-A", seed=0)
    env.reset()
    env.task._avoid_regions = lambda params: [(np.zeros(2), 1.0)]   # no room anywhere
    with pytest.raises(ValueError, match="no placement.*restarts.*can_goal_size"):
        env.reset()


def test_each_category_slides_on_the_table_with_its_own_friction() -> None:
    # Regression: the table's friction 0.8 out-ranked the can's and dish's 0.5 (MuJoCo takes the
    # pair's larger friction), so a 0.5 m/s slide went 1.15 / 1.06 / 1.50 cm for can / box / dish.
    from slidebench.envs.objects import CATEGORY_SPECS

    v0 = 0.5
    for category in ("can", "box", "dish"):
        params = {"object0_category": category, "object1_category": "none",
                  "object2_category": "none", "object0_size": 0.03}
        env = slidebench.make_env("PushEnv", seed=0, params=lambda rng, p=params: {
            **slidebench.task_space("PushEnv").sample(rng), **p})
        env.reset()
        task, d = env.task, env.physics.data.ptr
        import mujoco

        m = env.physics.model.ptr
        adr, dof = task._ids["slot_qpos"][0], task._ids["slot_dof"][0]
        d.qpos[adr:adr + 2] = (0.0, 0.0)
        d.qvel[:] = 0.0
        d.qvel[dof] = v0
        mujoco.mj_step(m, d, 400)      # 2 s: long enough to stop
        slid = float(d.qpos[adr]) - 0.0
        expected = v0 ** 2 / (2 * CATEGORY_SPECS[category].friction * 9.81)
        assert slid == pytest.approx(expected, rel=0.15), (category, slid, expected)


def test_objects_left_alone_earn_no_reward() -> None:
    # Without the noslip post-solver, resting objects creep by fractions of a micrometre; the
    # pre-training figures' "episodes that earned any reward" must not count that as a push.
    from slidebench.figures.pretraining import REWARDED

    env = slidebench.make_env("PushEnv", seed=1)
    still = np.zeros(env.action_spec().shape)
    still[:3] = env.task.workspace.to_action(np.array(env.task.home))
    for _ in range(10):
        ts = env.reset()
        episode_return = 0.0
        while not ts.last():
            ts = env.step(still)
            episode_return += ts.reward
        assert abs(episode_return) < REWARDED / 10, episode_return


def test_a_collision_in_a_chunks_last_substep_is_seen_in_that_chunk() -> None:
    # Deterministic version of the case above: drive the fingertip down until the next substep
    # takes it below TABLE_CONTACT_Z, integrate exactly that substep as a chunk, and check the
    # chunk's collision test. mj_step leaves site_xpos as computed before its last substep's
    # integration, so a check that reads it without recomputing kinematics misses this crossing.
    import mujoco

    env = slidebench.make_env("PushEnv", seed=0)
    env.reset()
    task = env.task
    m, d = env.physics.model.ptr, env.physics.data.ptr
    tip = task._ids["tip"]
    hand_set_point(m, d, np.array([0.0, 0.0, -0.05 - task.home[2]]))   # into the table
    probe = mujoco.MjData(m)
    for _ in range(2000):
        mujoco.mj_copyData(probe, m, d)
        mujoco.mj_step(m, probe, 1)
        mujoco.mj_kinematics(m, probe)
        if probe.site_xpos[tip, 2] < TABLE_CONTACT_Z:
            break
        mujoco.mj_step(m, d, 1)
    else:
        pytest.fail("the fingertip never reached the table")
    mujoco.mj_kinematics(m, d)
    assert d.site_xpos[tip, 2] >= TABLE_CONTACT_Z          # above before the substep
    task._collided = False
    mujoco.mj_step(m, d, 1)                                 # a chunk whose last substep crosses
    task.after_chunk(m, d)
    assert task._collided


@pytest.mark.parametrize("family", ["PushEnv", "TidyEnv"])
def test_the_hand_follows_its_path_in_free_space(family: str) -> None:
    # The controller feeds the path's velocity and acceleration forward (tabletop.Motion): above
    # the objects the fingertip ends every step on its target and never outruns the cosine
    # profile's 0.79 m/s peak. The weld before lagged and, bounded, let the arm run away.
    env = slidebench.make_env(family, seed=1)
    rng = np.random.default_rng(1)
    task = env.task
    env.reset()
    ws = task.workspace
    height = 0.13 if family == "PushEnv" else 0.32     # above the objects (and TidyEnv's racks)
    speeds: list[float] = []
    after = task.after_chunk

    def watch(m, d) -> None:
        after(m, d)
        speeds.append(float(np.linalg.norm(d.qvel[task._hand_dof])))

    task.after_chunk = watch
    for _ in range(20):
        action = ws.to_action(np.array([*rng.uniform(ws.low[:2], ws.high[:2]), height]))
        if task.actuated_fingers:
            action = np.append(action, 0.0)
        ts = env.step(action)
        tip = env.physics.data.ptr.site_xpos[task._ids["tip"]]
        assert np.linalg.norm(tip - task._target) < 1e-3
        if ts.last():
            env.reset()
    assert max(speeds) <= 0.8


def test_a_blocked_hand_presses_with_at_most_its_force_limit() -> None:
    # Whatever the command, the hand's actuators clamp at robot.HAND_FORCE_LIMIT per axis, so a
    # set point held far below the table presses the gripper onto it with no more than that.
    import mujoco

    from slidebench.envs.robot import HAND_FORCE_LIMIT

    env = slidebench.make_env("PushEnv-B", seed=0)
    env.reset()
    task = env.task
    m, d = env.physics.model.ptr, env.physics.data.ptr
    table = m.geom("table_top").id
    gripper = set(env.physics.bind(task.robot.collision_geoms).element_id.tolist())
    hand_set_point(m, d, np.array([0.25, 0.25, -0.3 - task.home[2]]))   # clear of the objects
    mujoco.mj_step(m, d, 400)
    force, f = 0.0, np.zeros(6)
    for i in range(d.ncon):
        pair = {int(d.contact[i].geom1), int(d.contact[i].geom2)}
        if table in pair and pair & gripper:
            mujoco.mj_contactForce(m, d, i, f)
            force += f[0]
    assert 0.9 * HAND_FORCE_LIMIT < force <= HAND_FORCE_LIMIT * 1.02
