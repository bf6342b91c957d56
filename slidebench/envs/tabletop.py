"""The shared tabletop scene and task logic of PushEnv and TidyEnv, and a lean composer Environment.

`TabletopTask` is a composer Task: a table arena, the Sawyer whose gripper is moved by a
force-limited impedance controller (robot.py), three object slots and per-category destination
markers. Families subclass it for
their parameters, reward and action. `TabletopEnvironment` is composer's Environment with a step
path that advances the physics in a few chunks per control step (the controller's set point moves
along a smooth straight path, one command per chunk) instead of one Python hook call per substep.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import dm_env
import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable
from dm_env import specs

from slidebench.envs import contacts
from slidebench.envs import objects as objs
from slidebench.envs.robot import NEUTRAL_QPOS, TIP_BELOW_HAND, ArmPoser, Sawyer
from slidebench.envs.spec import Params, TaskSpace

N_SLOTS = 3
OBJECT_FEATURES = 8              # x, y, z, one-hot category (3), size, mass
EPISODE_STEPS = 20               # paper: "Each episode terminates after 20 steps"
TABLE_HALF = (0.45, 0.5, 0.02)   # table top half-extents; the top surface is z = 0
ROBOT_BASE = (-0.75, 0.0, 0.0)   # Sawyer base behind the table edge, at table height
TABLE_CONTACT_Z = 0.001          # fingertips below this height touch the table
# Lowest fingertip target of either family's workspace (paper: the end-effector moves "in the
# constrained 3D space above the table"). Our choice, 5 mm: above the contact height, below every
# useful pushing or grasping height (the oracles use 10-12 mm). A floor 1 cm below the table top
# (before issue 15) made a saturated z action end the episode at no cost, and SLIDE's skills
# learned to do that from ~200k iterations; with the floor, the hand does not reach the table under
# saturated downward actions (tests/test_contacts.py), so the paper's collision termination is kept
# but does not fire in practice.
WORKSPACE_FLOOR_Z = 0.005
PLACE_TRIES = 200                # draws per object before a placement restarts (our choice)
PLACE_RESTARTS = 50              # whole-placement restarts before an error (our choice)
PLACE_CLEARANCE = 0.01           # gap between two objects' footprint circles at reset, m
HIDDEN = np.array([0.0, 0.0, -1.0])   # where markers of absent categories go (below the table)
# Our choice: below every category's friction (0.5 .. 0.9), because MuJoCo takes the larger of a
# pair's frictions: with the 0.8 used before, cans and dishes slid like boxes (issue 14).
TABLE_FRICTION = (0.3, 0.005, 0.0001)
# The convex collider's tolerance (our choice; MuJoCo's default 1e-6): at 1e-6 it now and then
# stopped on a wrong normal while a finger pad slid over a can's top, reporting (and pushing out) a
# 22 mm sideways penetration for one chunk between 2 mm vertical ones (tests/test_contacts.py).
CCD_TOLERANCE = 1e-8
# Iterations of MuJoCo's noslip post-solver: MuJoCo's default, 0 (our choice). composer's arena.xml
# sets 5 with noslip_tolerance 0, so all 5 ran on every substep (until session 19) and cost 55% of
# the physics (78 against 34 us per substep). It post-processes the friction rows to remove the
# slip their soft time constant allows, which contacts.py sets on purpose. Without it, free 0.5
# and 1 m/s slides stop within 1.2% of where they did (within 1.8% of Coulomb's distance); of
# tests/test_pushing.py's 6 strikes, the 1 ms physics' rest within 3.4 mm of where they did, and
# at 2.5 ms they rest within 1.1 cm of 1 ms (before: 0.9 cm) and hop at most 3.4 mm (4.0 mm).
NOSLIP_ITERATIONS = 0

ParamsSource = Mapping[str, Any] | Callable[[np.random.Generator], Mapping[str, Any]] | None


@dataclass(frozen=True)
class Motion:
    """Physics timing of one control step, the end-effector speed limit and the set point's lead.

    Our choices. 2.5 ms steps with the implicit-fast integrator, 120 substeps = 0.3 s per control
    step, at most 0.15 m of end-effector travel per step on a cosine velocity profile (peak
    0.79 m/s) so that a pushed object stops within a few cm. Each step's path starts where the
    last one ended (inside the workspace, wherever a contact holds the fingertip). The hand's
    command is set every `chunk` substeps (10 chunks per control step); its set point (an
    integrator, robot.py) moves linearly within a chunk to where the chunk's end needs it, so the
    force on the hand has no steps.

    Why 2.5 ms (10 ms before issue 14, 5 ms until session 18): a full-speed stroke meets an object
    up to 4 mm deep within one 5 ms step, the object goes from rest to the pusher's speed in that
    one step, and MuJoCo's convex contact model then lifts it off the table at about mu x its new
    sliding speed: struck cans, boxes and dishes hopped 7-13 mm and flew without friction. Over a
    grid of 72 strikes (tests/test_pushing.py's strike; heights, offsets, yaws, stroke phases) the
    objects came to rest a median 2.4 cm (at most 8.0 cm) from where they do at 1 ms steps; at
    2.5 ms a median 0.3 cm (at most 1.5 cm), hops at most 3.6 mm (with the friction rows' 30 ms,
    contacts.py); at 3.3 ms cans still slid 0.7 cm long. The normal rows' 10 ms time constant
    (objects.py) stays. It doubles the physics per control step.

    The set point leads the path by what free motion needs (the damping's and the mass's share of
    the force: `robot.HAND_DAMPING / k` x the path's velocity plus `HAND_MASS / k` x its
    acceleration), so the fingertip follows the path itself. Relative to the fingertip, per axis,
    the set point may be at most `lead_margin` farther than that: a blocked or lagging fingertip is
    pulled by at most k x `lead_margin` beyond the path's own need (and never by more than the
    actuators' force limit), and one released catches up at no more than the path's speed plus
    k / d x `lead_margin` (0.14 m/s), instead of surging.
    """

    timestep: float = 0.0025
    substeps: int = 120
    chunk: int = 12
    max_travel: float = 0.15
    lead_margin: float = 0.005


DEFAULT_MOTION = Motion()


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box that normalised actions in [-1, 1] map onto (fingertip position, m)."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]

    def to_position(self, action: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low), np.asarray(self.high)
        return low + (np.clip(action[:3], -1.0, 1.0) + 1.0) * 0.5 * (high - low)

    def to_action(self, position: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low), np.asarray(self.high)
        return np.clip(2.0 * (np.asarray(position) - low) / (high - low) - 1.0, -1.0, 1.0)


def object_state(task: TabletopTask, obs: Mapping[str, np.ndarray], i: int
                 ) -> tuple[str, float, np.ndarray]:
    """Category, size and centre of object slot i (for the scripted oracles)."""
    return (task.params[f"object{i}_category"], float(task.params[f"object{i}_size"]),
            np.asarray(obs["objects"][i, :3]))


class TableArena(composer.Arena):
    """A table with a floor, a light and two cameras."""

    def _build(self, name: str = "table") -> None:
        super()._build(name=name)
        root = self._mjcf_root
        root.visual.quality.shadowsize = 0      # 1.3 ms vs 43 ms per 256x256 frame here
        root.visual.quality.offsamples = 0
        root.visual.headlight.ambient = (0.5, 0.5, 0.5)
        root.worldbody.add("geom", name="floor", type="plane", size=(2, 2, 0.1),
                           pos=(0, 0, -0.75), rgba=(0.8, 0.8, 0.8, 1),
                           solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP)
        self.table = root.worldbody.add(
            "geom", name="table_top", type="box", size=TABLE_HALF, pos=(0, 0, -TABLE_HALF[2]),
            rgba=(0.72, 0.6, 0.45, 1), friction=TABLE_FRICTION,
            solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP)
        # Four visual legs down to the floor (our choice; contype 0, static: no dynamics).
        for sx in (-1, 1):
            for sy in (-1, 1):
                root.worldbody.add(
                    "geom", name=f"table_leg_{sx:+d}{sy:+d}".replace("+", "p").replace("-", "m"),
                    type="box", size=(0.025, 0.025, 0.5 * (0.75 - 2 * TABLE_HALF[2])),
                    pos=(sx * (TABLE_HALF[0] - 0.04), sy * (TABLE_HALF[1] - 0.04),
                         -2 * TABLE_HALF[2] - 0.5 * (0.75 - 2 * TABLE_HALF[2])),
                    rgba=(0.55, 0.45, 0.34, 1), contype=0, conaffinity=0, group=1)
        root.worldbody.add("camera", name="overview", pos=(0.95, 0.0, 0.85),
                           xyaxes=(0, 1, 0, -0.6, 0, 0.8))
        root.worldbody.add("camera", name="top", pos=(0.0, 0.0, 1.3), xyaxes=(0, 1, 0, -1, 0, 0))


class TabletopTask(composer.Task, abc.ABC):
    """Common scene, episode initialisation, observation and termination of both families."""

    family: str
    workspace: Workspace
    actuated_fingers: bool
    spawn_low: tuple[float, float] = (-0.2, -0.2)
    spawn_high: tuple[float, float] = (0.2, 0.2)
    home = (0.0, 0.0, 0.2)
    # Object-fingertip contact time constants (normal rows, friction rows): near-hard unless the
    # family says otherwise (see contacts.FINGERTIP_FRICTION_SOLREF).
    fingertip_solref: tuple[float, float] = objs.CONTACT_SOLREF
    fingertip_friction_solref: tuple[float, float] = objs.CONTACT_SOLREF

    def __init__(self, space: TaskSpace, params: ParamsSource, seed: int | None,
                 motion: Motion = DEFAULT_MOTION) -> None:
        self._space = space
        self._params_source = params
        self._fixed = space.validate(params) if isinstance(params, Mapping) else None
        self._rng = np.random.default_rng(seed)
        self.motion = motion
        self.params: Params = {}
        self._arena = TableArena()
        self._arena.mjcf_model.option.timestep = motion.timestep
        self._arena.mjcf_model.option.integrator = "implicitfast"
        self._arena.mjcf_model.option.ccd_tolerance = CCD_TOLERANCE
        self._arena.mjcf_model.option.noslip_iterations = NOSLIP_ITERATIONS
        self._robot = Sawyer(actuated_fingers=self.actuated_fingers)
        self._arena.attach(self._robot).pos = ROBOT_BASE
        # slide positions = the fingertip's offset from home
        self._robot.carriage.pos = np.add(self.home, (0, 0, TIP_BELOW_HAND)) - ROBOT_BASE
        self._slots = [objs.ObjectSlot(name=f"object{i}") for i in range(N_SLOTS)]
        for i, slot in enumerate(self._slots):
            # Default pose (qpos0) apart and off the table: resets and the one-off arm settling
            # start from qpos0, where overlapping slots would cost a contact-heavy mj_forward.
            self._arena.add_free_entity(slot).pos = (1.2 + 0.3 * i, 0.0, 0.0)
        self._markers = {
            c: self._arena.mjcf_model.worldbody.add("body", name=f"{c}_marker", mocap=True,
                                                    pos=(0, 0, -1)).add(
                "geom", type="cylinder", size=(0.05, 0.0008), contype=0, conaffinity=0,
                rgba=objs.CATEGORY_RGBA[c][:3] + (0.45,), group=2)
            for c in objs.CATEGORIES
        }
        self._build_family(self._arena)
        contacts.add_object_pairs(self._arena.mjcf_model, [s.geom for s in self._slots],
                                  [self._arena.table, *self._robot.collision_geoms,
                                   *self._family_collision_geoms()],
                                  fingertips=self._robot.collision_geoms,
                                  fingertip_solref=self.fingertip_solref,
                                  fingertip_friction_solref=self.fingertip_friction_solref)
        self._ids: dict[str, Any] = {}          # compiled-model indices, set in after_compile
        self._steps = 0
        self._collided = False
        self._target = np.array(self.home)
        self._start = np.array(self.home)
        self._home_qpos: np.ndarray | None = None
        self._poser: ArmPoser | None = None     # set in after_compile
        self._tip = 0
        self._hand_act = slice(0, 0)
        self._hand_qpos = self._hand_dof = np.zeros(0, dtype=int)
        self._act = slice(0, 0)                 # the set points' entries in d.act
        self._feedforward = (0.0, 0.0, 0.0)     # the set point's lead per unit path velocity and
                                                # acceleration (from the model), and the margin
        self.set_timesteps(control_timestep=motion.timestep * motion.substeps,
                           physics_timestep=motion.timestep)
        self._observables = {
            "gripper": observable.Generic(self._gripper_features),
            "objects": observable.Generic(self._object_features),
            "object_mask": observable.Generic(self._object_mask),
        }
        for obs in self._observables.values():
            obs.enabled = True

    # ----- family hooks -------------------------------------------------------------------
    def _build_family(self, arena: TableArena) -> None:
        """Add family-specific static geometry (racks) to the arena."""

    def _family_collision_geoms(self) -> list[mjcf.Element]:
        """The family's static geoms objects can touch (given explicit contact pairs)."""
        return []

    @abc.abstractmethod
    def _apply_family_params(self, physics: mjcf.Physics, params: Params) -> None:
        """Place markers and edit family geometry for a new episode's parameters."""

    @abc.abstractmethod
    def _reward(self, physics: mjcf.Physics) -> float:
        """This step's reward; called once after each control step."""

    def _finger_command(self, action: np.ndarray) -> float | None:
        """Target finger closure in [0, 1] (1 = closed), or None when the fingers are fixed."""
        return None

    @abc.abstractmethod
    def make_oracle(self) -> Callable[[dm_env.TimeStep], np.ndarray]:
        """The family's scripted oracle policy for this task instance."""

    @abc.abstractmethod
    def return_bound(self) -> float:
        """An upper bound on the return (discounted or not) any policy can collect in this task
        instance: what a value estimate of it may not exceed."""

    @property
    def rng(self) -> np.random.Generator:
        """The task's random stream (parameters and placements); checkpointed by the loop."""
        return self._rng

    def reseed(self, seed: int | None) -> None:
        """Restart the task's random stream (parameters and placements)."""
        self._rng = np.random.default_rng(seed)

    def _avoid_regions(self, params: Params) -> list[tuple[np.ndarray, float]]:
        """Discs (centre, radius) where an object must not start, e.g. its own goal."""
        return []

    # ----- composer Task API ---------------------------------------------------------------
    @property
    def root_entity(self) -> composer.Entity:
        return self._arena

    @property
    def observables(self) -> dict:
        return self._observables

    @property
    def robot(self) -> Sawyer:
        return self._robot

    @property
    def space(self) -> TaskSpace:
        return self._space

    def action_spec(self, physics: mjcf.Physics) -> specs.BoundedArray:
        dim = 4 if self.actuated_fingers else 3
        low = -np.ones(dim)
        if self.actuated_fingers:
            low[3] = 0.0
        return specs.BoundedArray((dim,), np.float64, low, np.ones(dim), name="action")

    def _resolve_ids(self, physics: mjcf.Physics) -> dict[str, Any]:
        m = physics.model.ptr
        name = physics.model.name2id
        ids: dict[str, Any] = {
            "tip": name(f"{self._robot.mjcf_model.model}/tip", "site"),
            "hand_act": np.array([name(f"{self._robot.mjcf_model.model}/{a.name}", "actuator")
                                  for a in self._robot.hand_actuators], dtype=int),
            "hand_qpos": np.array([
                m.jnt_qposadr[name(f"{self._robot.mjcf_model.model}/{j.name}", "joint")]
                for j in self._robot.hand_joints], dtype=int),
            "hand_dof": np.array([
                m.jnt_dofadr[name(f"{self._robot.mjcf_model.model}/{j.name}", "joint")]
                for j in self._robot.hand_joints], dtype=int),
            "carriage": name(f"{self._robot.mjcf_model.model}/carriage", "body"),
            "markers": {c: int(m.body_mocapid[name(f"{c}_marker", "body")])
                        for c in objs.CATEGORIES},
            "marker_geoms": {c: int(m.body_geomadr[name(f"{c}_marker", "body")])
                             for c in objs.CATEGORIES},
            "slot_geoms": [name(f"object{i}/geom", "geom") for i in range(N_SLOTS)],
            "finger_act": np.array([name(f"{self._robot.mjcf_model.model}/{a.name}", "actuator")
                                    for a in self._robot.finger_actuators], dtype=int),
            "arm_qpos": np.array([m.jnt_qposadr[name(f"{self._robot.mjcf_model.model}/{j.name}",
                                                    "joint")] for j in self._robot.joints]),
            "fingers_qpos": np.array([
                m.jnt_qposadr[name(f"{self._robot.mjcf_model.model}/{j.name}", "joint")]
                for j in self._robot.finger_joints], dtype=int),
        }
        # add_free_entity puts the free joint on an attachment frame, the geom's parent body.
        frames = [m.body_parentid[m.geom_bodyid[g]] for g in ids["slot_geoms"]]
        ids["slot_qpos"] = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in frames])
        ids["slot_dof"] = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in frames])
        return ids

    def _settle_home(self, physics: mjcf.Physics) -> np.ndarray:
        """The arm's posture holding the hand at home, posed once from Rethink's neutral pose."""
        d = physics.data.ptr
        assert self._poser is not None
        d.qpos[self._ids["hand_qpos"]] = 0.0
        mujoco.mj_kinematics(physics.model.ptr, d)
        return self._poser.solve(d, start=np.asarray(NEUTRAL_QPOS))

    def pose_arm(self, physics: mjcf.Physics) -> None:
        """Pose the arm onto the hand (for the eye: renders and recordings read it; the physics
        never does)."""
        assert self._poser is not None
        self._poser.pose(physics.data.ptr)

    def _draw_params(self) -> Params:
        if self._fixed is not None:
            return dict(self._fixed)
        if callable(self._params_source):
            return self._space.validate(self._params_source(self._rng))
        return self._space.sample(self._rng)

    def after_compile(self, physics: mjcf.Physics, random_state: Any) -> None:
        # Composer compiles again on the first reset: ids and the home posture are per model.
        self._ids = self._resolve_ids(physics)
        self._home_qpos = None
        m = physics.model.ptr
        self._poser = ArmPoser(physics, self._robot)
        self._tip = int(self._ids["tip"])
        self._hand_qpos = self._ids["hand_qpos"]
        self._hand_dof = self._ids["hand_dof"]
        act = self._ids["hand_act"]
        self._hand_act = slice(int(act[0]), int(act[-1]) + 1)
        assert list(act) == list(range(act[0], act[0] + 3)) and m.actuator_actadr[act[0]] >= 0
        self._act = slice(int(m.actuator_actadr[act[0]]), int(m.actuator_actadr[act[0]]) + 3)
        stiffness = float(m.actuator_gainprm[act[0], 0])
        self._feedforward = (-float(m.actuator_biasprm[act[0], 2]) / stiffness,
                             float(m.body_subtreemass[self._ids["carriage"]]) / stiffness,
                             self.motion.lead_margin)

    def initialize_episode(self, physics: mjcf.Physics, random_state: Any) -> None:
        ids = self._ids
        params = self._draw_params()
        self.params = params
        m, d = physics.model.ptr, physics.data.ptr
        for i, geom in enumerate(ids["slot_geoms"]):
            category = params[f"object{i}_category"]
            objs.reshape(m, geom, None if category == "none" else category,
                         params[f"object{i}_size"])
        contacts.refresh(m)
        self._apply_family_params(physics, params)
        objs.finalize_edits(m, d)
        if self._home_qpos is None:
            self._home_qpos = self._settle_home(physics)
        d.qpos[:] = m.qpos0
        d.qvel[:] = 0
        d.qpos[ids["arm_qpos"]] = self._home_qpos
        self._place_objects(d, params)
        d.ctrl[:] = 0.0
        d.act[:] = 0.0                  # the hand's set point at home (slides 0)
        self._start = np.array(self.home)
        self._target = np.array(self.home)
        self._steps = 0
        self._collided = False
        self._on_episode_start(physics)

    def _on_episode_start(self, physics: mjcf.Physics) -> None:
        """Family bookkeeping after the initial state is set (before the first observation)."""

    def _place_objects(self, d: mujoco.MjData, params: Params) -> None:
        """rho(s|w): uniform non-overlapping placements at rest on the table, outside the
        family's avoid regions.

        Each object gets `PLACE_TRIES` draws; when one finds no spot, the whole placement starts
        again (an early object may have taken the only room), at most `PLACE_RESTARTS` times,
        then one error names the parameters. Why not keep the last draw: an object inside
        another or inside a goal is a broken episode (it pops apart, or pays for nothing).
        """
        ids = self._ids
        avoid = self._avoid_regions(params)
        present = [i for i in range(N_SLOTS) if params[f"object{i}_category"] != "none"]
        for _ in range(PLACE_RESTARTS):
            spots = self._draw_spots(params, present, avoid)
            if spots is not None:
                break
        else:
            raise ValueError(
                f"{self.family}: no placement of the objects clear of each other and of the "
                f"present categories' goal regions after {PLACE_RESTARTS} restarts of "
                f"{PLACE_TRIES} draws per object; parameters: {dict(params)}")
        for i in range(N_SLOTS):
            adr = ids["slot_qpos"][i]
            if i not in spots:
                d.qpos[adr:adr + 7] = (0.3 * i, 0.0, objs.PARK_Z, 1, 0, 0, 0)
                continue
            spec = objs.CATEGORY_SPECS[params[f"object{i}_category"]]
            xy = spots[i]
            yaw = self._rng.uniform(-np.pi, np.pi)
            d.qpos[adr:adr + 7] = (xy[0], xy[1], spec.half_height(params[f"object{i}_size"]),
                                   np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))

    def _draw_spots(self, params: Params, present: list[int],
                    avoid: list[tuple[np.ndarray, float]]) -> dict[int, np.ndarray] | None:
        """One attempt at centres for the present slots, or None when an object found no room."""
        placed: dict[int, tuple[np.ndarray, float]] = {}
        for i in present:
            spec = objs.CATEGORY_SPECS[params[f"object{i}_category"]]
            radius = spec.footprint_radius(params[f"object{i}_size"])
            for _ in range(PLACE_TRIES):
                xy = self._rng.uniform(self.spawn_low, self.spawn_high)
                clear = all(np.linalg.norm(xy - c) > radius + r + PLACE_CLEARANCE
                            for c, r in placed.values())
                if clear and all(np.linalg.norm(xy - c) > r for c, r in avoid):
                    placed[i] = (xy, radius)
                    break
            else:
                return None
        return {i: xy for i, (xy, _) in placed.items()}

    def before_step(self, physics: mjcf.Physics, action: np.ndarray, random_state: Any) -> None:
        action = np.asarray(action, dtype=np.float64)
        goal = self.workspace.to_position(action)
        self._start = self._target
        delta = goal - self._start
        dist = float(np.linalg.norm(delta))
        if dist > self.motion.max_travel:
            delta *= self.motion.max_travel / dist
        self._target = self._start + delta
        closure = self._finger_command(action)
        if closure is not None:
            physics.data.ptr.ctrl[self._ids["finger_act"]] = (1.0 - closure) * 0.04
        self._before_motion(physics)

    def _before_motion(self, physics: mjcf.Physics) -> None:
        """Family bookkeeping before the physics advances (e.g. previous object positions)."""

    def before_chunk(self, d: mujoco.MjData, fraction: float) -> None:
        """Command the hand's set point to reach, at this chunk's end (`fraction` of the step),
        the cosine path's point plus the free-motion lead, within `Motion.lead_margin` of that
        lead from the fingertip, per axis (see Motion)."""
        motion = self.motion
        period = motion.timestep * motion.substeps
        angle = math.pi * fraction
        s = 0.5 - 0.5 * math.cos(angle)
        ds = 0.5 * math.pi * math.sin(angle) / period
        dds = 0.5 * math.pi * math.pi * math.cos(angle) / (period * period)
        per_velocity, per_acceleration, margin = self._feedforward
        span = motion.timestep * motion.chunk
        # the fingertip's offset from home is the slides' position; where it will be at the
        # chunk's end if it keeps its speed is what the set point is compared with
        q = d.qpos[self._hand_qpos].tolist()
        qdot = d.qvel[self._hand_dof].tolist()
        start, delta = self._start.tolist(), (self._target - self._start).tolist()
        home = self.home
        act = d.act[self._act].tolist()
        for k in range(3):              # scalar maths: a third of the numpy version's cost
            lead = delta[k] * (per_velocity * ds + per_acceleration * dds)
            ahead = q[k] + qdot[k] * span
            offset = start[k] + s * delta[k] - home[k] + lead - ahead
            offset = min(max(offset, min(lead, 0.0) - margin), max(lead, 0.0) + margin)
            d.ctrl[self._hand_act.start + k] = (ahead + offset - act[k]) / span

    def after_chunk(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """Check for a table collision at the state the chunk ended in. mj_step leaves positions
        as computed before its last substep's integration, so kinematics are recomputed first
        (a collision in a chunk's last substep was seen one step late, or not at all)."""
        mujoco.mj_kinematics(m, d)
        if d.site_xpos[self._ids["tip"], 2] < TABLE_CONTACT_Z:
            self._collided = True

    def after_step(self, physics: mjcf.Physics, random_state: Any) -> None:
        self._steps += 1
        self._last_reward = self._reward(physics)

    def get_reward(self, physics: mjcf.Physics) -> float:
        return self._last_reward

    def get_discount(self, physics: mjcf.Physics) -> float:
        return 0.0 if self._collided else 1.0

    def should_terminate_episode(self, physics: mjcf.Physics) -> bool:
        return self._collided or self._steps >= EPISODE_STEPS

    # ----- observations ---------------------------------------------------------------------
    def observation(self, physics: mjcf.Physics) -> dict[str, np.ndarray]:
        """The current observation, as the enabled observables report it."""
        return {"gripper": self._gripper_features(physics),
                "objects": self._object_features(physics),
                "object_mask": self._object_mask(physics)}

    def object_positions(self, physics: mjcf.Physics) -> np.ndarray:
        """[N_SLOTS, 3] object centres (parked slots report their parking spot)."""
        q = physics.data.ptr.qpos
        return np.stack([q[a:a + 3] for a in self._ids["slot_qpos"]])

    def _gripper_features(self, physics: mjcf.Physics) -> np.ndarray:
        return physics.data.ptr.site_xpos[self._ids["tip"]].copy()

    def _object_features(self, physics: mjcf.Physics) -> np.ndarray:
        feats = np.zeros((N_SLOTS, OBJECT_FEATURES))
        positions = self.object_positions(physics)
        m = physics.model.ptr
        for i in range(N_SLOTS):
            category = self.params.get(f"object{i}_category", "none")
            if category == "none":
                continue
            feats[i, :3] = positions[i]
            feats[i, 3 + objs.CATEGORIES.index(category)] = 1.0
            feats[i, 6] = self.params[f"object{i}_size"]
            feats[i, 7] = m.body_mass[m.geom_bodyid[self._ids["slot_geoms"][i]]]
        return feats

    def _object_mask(self, physics: mjcf.Physics) -> np.ndarray:
        return np.array([float(self.params.get(f"object{i}_category", "none") != "none")
                         for i in range(N_SLOTS)])

    def present_categories(self, params: Params | None = None) -> set[str]:
        """The categories of this episode's objects."""
        p = self.params if params is None else params
        return {p[f"object{i}_category"] for i in range(N_SLOTS)} - {"none"}

    def set_marker(self, d: mujoco.MjData, m: mujoco.MjModel, category: str,
                   pos: np.ndarray, radius: float) -> None:
        """Show a category's destination marker (a flat disc) at `pos` with `radius`."""
        d.mocap_pos[self._ids["markers"][category]] = pos
        g = self._ids["marker_geoms"][category]
        m.geom_size[g, 0] = radius
        m.geom_rbound[g] = float(np.hypot(radius, m.geom_size[g, 1]))
        m.geom_aabb[g, 3:5] = radius


class TabletopEnvironment(composer.Environment):
    """composer.Environment whose control step advances the physics in chunks of raw mj_step.

    Stock composer calls Python hooks and the observation updater at every substep (0.62x the
    speed of raw MuJoCo here). No observable of ours needs substep buffering, delay or noise,
    and the only intra-step control is the hand-target path, so one hook per chunk and one
    observation read per control step are exact for this task.
    """

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        if self._reset_next_step:  # type: ignore[has-type]
            self._reset_next_step = False
            return self.reset()
        task: TabletopTask = self._task
        self._hooks.before_step(self._physics_proxy, action, self._random_state)
        m, d = self._physics.model.ptr, self._physics.data.ptr
        n_chunks = task.motion.substeps // task.motion.chunk
        for i in range(n_chunks):
            task.before_chunk(d, (i + 1) / n_chunks)
            mujoco.mj_step(m, d, task.motion.chunk)
            task.after_chunk(m, d)      # leaves kinematics current for the observation
        self._hooks.after_step(self._physics_proxy, self._random_state)
        reward = task.get_reward(self._physics_proxy)
        discount = task.get_discount(self._physics_proxy)
        # Read the observables once per control step; composer's updater would schedule one
        # read per substep, and these observables have no buffering, delay or noise.
        obs = task.observation(self._physics_proxy)
        if task.should_terminate_episode(self._physics_proxy):
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, obs)
        return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, obs)


def make_environment(task: TabletopTask, seed: int | None) -> TabletopEnvironment:
    """Wrap a task in the lean environment (no MJCF recompiles between episodes)."""
    return TabletopEnvironment(task, random_state=seed, strip_singleton_obs_buffer_dim=True,
                               recompile_mjcf_every_episode=False, legacy_step=False)
