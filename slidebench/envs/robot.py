"""The Sawyer arm as a composer entity, modelled from Rethink Robotics' published kinematics.

The end effector is a gripper on a Cartesian carriage (three slide joints) driven by a
force-limited impedance controller, and the 7-DoF arm is posed onto it by inverse kinematics for
the eye (renders, recordings). Why (issue 14): the paper's controller is end-effector position
control with the gripper's orientation fixed. Driving the hand of a dynamic 7-DoF arm through a
soft mocap weld, as before, let the arm's own dynamics win over the weld whenever the weld's force
was bounded (as it must be, so that contacts stay bounded): in 20 of 40 PushEnv oracle episodes the
hand tilted away and the arm flew off the table, up to 1.3 m high. A robot arm under Cartesian
impedance control behaves at its end effector as a mass on a spring and damper whose force is
limited; the carriage is exactly that, with the arm's reflected mass, and nothing else moves it.

Why primitive geoms and published values for the arm: the link lengths, joint axes and joint
limits are the Sawyer URDF's (`sawyer_description`), so the posed arm's reach and posture match
the real robot. The Sawyer's look comes from Rethink's visual meshes as packaged by Meta-World
(MIT, decimated; see assets/sawyer/ORIGIN.md), expressed in the same URDF link frames, visual
only and massless (issue 14, item 8: a reader of a figure should see a Sawyer); hidden capsules
(geom group 3) carry the URDF link masses. No arm link collides or touches the carriage: only the
gripper's geoms take part in contacts, which keeps each physics step cheap.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from dm_control import composer, mjcf
from scipy.spatial.transform import Rotation

from slidebench.envs import objects as objs

# (name, parent-frame xyz, parent-frame rpy, lower, upper, mass kg, capsule from->to in link frame)
# Joint origins, limits and masses: Sawyer URDF (right_j0..right_j6). Capsules: our approximation.
_JOINTS = (
    ("right_j0", (0.0, 0.0, 0.08), (0.0, 0.0, 0.0), -3.0503, 3.0503, 5.3213,
     ((0.0, 0.0, 0.0), (0.081, 0.05, 0.237)), 0.07),
    ("right_j1", (0.081, 0.05, 0.237), (-np.pi / 2, np.pi / 2, 0.0), -3.8095, 2.2736, 4.505,
     ((0.0, 0.0, 0.0), (0.0, -0.14, 0.1425)), 0.06),
    ("right_j2", (0.0, -0.14, 0.1425), (np.pi / 2, 0.0, 0.0), -3.0426, 3.0426, 1.745,
     ((0.0, 0.0, 0.0), (0.0, -0.042, 0.26)), 0.055),
    ("right_j3", (0.0, -0.042, 0.26), (-np.pi / 2, 0.0, 0.0), -3.0439, 3.0439, 2.5097,
     ((0.0, 0.0, 0.0), (0.0, -0.125, -0.1265)), 0.05),
    ("right_j4", (0.0, -0.125, -0.1265), (np.pi / 2, 0.0, 0.0), -2.9761, 2.9761, 1.1136,
     ((0.0, 0.0, 0.0), (0.0, 0.031, 0.275)), 0.045),
    ("right_j5", (0.0, 0.031, 0.275), (-np.pi / 2, 0.0, 0.0), -2.9761, 2.9761, 1.5625,
     ((0.0, 0.0, 0.0), (0.0, -0.11, 0.1053)), 0.045),
    ("right_j6", (0.0, -0.11, 0.1053), (-np.pi / 2, -0.17453, np.pi), -4.7124, 4.7124, 0.3292,
     ((0.0, 0.0, -0.02), (0.0, 0.0, 0.02)), 0.04),
)
MESH_DIR = Path(__file__).parent / "assets" / "sawyer"
# Meta-World's pose of the pedestal mesh in the arm-base frame (its xyz_base.xml), and of the head
# on right_l0 (the URDF's head joint origin).
_PEDESTAL_POSE = ((0.26, 0.345, -0.91488), (0.5, 0.5, -0.5, -0.5))
_HEAD_POS = (0.0, 0.0, 0.2965)
_HAND_OFFSET = 0.0245            # right_hand frame on right_l6 (URDF)
NEUTRAL_QPOS = (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 1.5708)   # Rethink's neutral pose

# The end-effector carriage's impedance controller (our choices, issue 14). Moving mass 1 kg: the
# arm's reflected mass at the end effector under impedance control, a few kg on a real Sawyer,
# kept low so that a push transfers little momentum; stiffness 3000 N/m with critical damping
# (time constant ~18 ms, like the 20 ms weld before) tracks the 0.15 m steps once the controller
# feeds the path's velocity and acceleration forward (tabletop.Motion); the force limit, per axis,
# bounds what the gripper presses anything with: twice the 8 N the steepest step needs in free
# motion, far below what a 12 mm shelf or an object takes.
HAND_MASS = 1.0
HAND_STIFFNESS = 3000.0
HAND_DAMPING = 2.0 * float(np.sqrt(HAND_STIFFNESS * HAND_MASS))
HAND_FORCE_LIMIT = 16.0
HAND_AXES = ("x", "y", "z")
HAND_DOWN = (0.0, 1.0, 0.0, 0.0)       # the hand's fixed orientation: fingers pointing down
IK_ITERATIONS = 100                     # damped least squares, warm-started (our choice)
IK_DAMPING = 0.05
IK_TOLERANCE = 1e-4                     # m, and rad

# Electric parallel gripper (our dimensions, close to Rethink's standard gripper).
GRIPPER_BASE_HALF = (0.025, 0.045, 0.02)
GRIPPER_BASE_MASS = 0.3
PAD_MASS = 0.05
FINGER_HALF = (0.012, 0.006, 0.03)      # x (width), y (thickness), z (half length)
FINGER_TRAVEL = 0.04                    # each finger slides this far from the closed position
FINGER_GAP_CLOSED = 0.002               # half-gap between the fingers when closed
# The finger drive's reflected inertia (kg) and damping (N s/m), our choices (session 12): a light
# finger (0.01 kg armature) squeezing a light object made a soft contact of tiny effective mass, and
# TidyEnv's grasps pressed objects 7.5 mm into the pads (per 5 ms step, 40 oracle episodes; once a
# collider normal flip then threw the hand up at 1.7 m/s); at 0.5 kg, with the damping raised to
# keep the closing motion from ringing (damping ratio ~0.4 with kp 300), at most 4.2 mm on every
# TidyEnv target and the family, oracle returns unchanged.
FINGER_ARMATURE = 0.5
FINGER_DAMPING = 10.0
PAD_FRICTION = 1.5                      # rubber finger pads: TidyEnv's grasps hold by friction
# PushEnv's welded fingers are one pusher: a vertical capsule about as wide as the closed pads,
# reaching as low as they did. Our choice (session 17): with the closed pads' box, a fast low sweep
# (tests/test_contacts.py) caught an object's rim or edge on a pad's corner, where the contact
# normal flips between the top and the side as the pad moves on, and objects were thrown off at up
# to 5 m/s (0.9 % of adversarial episodes; 19 times in SAC's 800k PushEnv-A transitions). A round
# pusher's contact normal turns smoothly, so nothing stores depth to release.
PUSHER_RADIUS = FINGER_HALF[0] + 0.001
# Our choice (session 17): the parts that only push (PushEnv's pusher and both families' gripper
# base) at the friction of hard plastic. With rubber (1.5) and the base at MuJoCo's default 1.0 a
# box tilted into the corner between the pusher and the base's underside stayed wedged there:
# with mu1 x mu2 >= 1 friction locks a body in a right-angled corner, its contacts held 11 mm of
# depth at 5 kN and threw it at 5 m/s when the hand moved on. MuJoCo mixes a pair's frictions by
# taking the larger, so every object keeps its own (0.5 .. 0.9) against these parts.
HARD_FRICTION = 0.5
TIP_BELOW_HAND = 2 * GRIPPER_BASE_HALF[2] + 2 * FINGER_HALF[2]


def _quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) as a MuJoCo (w, x, y, z) quaternion."""
    x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()   # lower-case: extrinsic, as URDF
    return np.array([w, x, y, z])


class Sawyer(composer.Entity):
    """7-DoF Sawyer with a parallel gripper; `actuated_fingers=False` puts one pusher where the
    closed fingers would be (PushEnv: "the fingers are fixed")."""

    def _build(self, actuated_fingers: bool = True, name: str = "sawyer") -> None:
        self._mjcf_root = mjcf.RootElement(model=name)
        self._actuated = actuated_fingers
        default = self._mjcf_root.default
        default.joint.damping = 2.0
        default.joint.armature = 0.1
        default.geom.contype = 0
        default.geom.conaffinity = 0
        default.geom.rgba = (0.55, 0.08, 0.08, 1.0)
        default.geom.group = 1

        for mesh in ("pedestal", "base", "head", *(f"l{k}" for k in range(7))):
            self._mjcf_root.asset.add("mesh", name=mesh, file=str(MESH_DIR / f"{mesh}.stl"),
                                      inertia="shell")
        visual = {"type": "mesh", "mass": 0.0, "group": 1}
        body = self._mjcf_root.worldbody.add("body", name="base", pos=(0, 0, 0))
        body.add("geom", type="cylinder", size=(0.08, 0.04), pos=(0, 0, 0.0), mass=2.0687,
                 rgba=(0.2, 0.2, 0.2, 1), group=3)
        body.add("geom", name="base_mesh", mesh="base", **visual)
        body.add("geom", name="pedestal_mesh", mesh="pedestal", pos=_PEDESTAL_POSE[0],
                 quat=_PEDESTAL_POSE[1], rgba=(0.2, 0.2, 0.2, 1), **visual)
        self._joints = []
        for idx, (jname, xyz, rpy, _low, _high, mass, (p0, p1), radius) in enumerate(_JOINTS):
            body = body.add("body", name=f"right_l{idx}", pos=xyz, quat=_quat(rpy), gravcomp=1)
            # Unlimited in the physics: the arm is posed by `ArmPoser` (which keeps the URDF
            # limits) and is never driven, so a limit row would only add solver work.
            self._joints.append(body.add("joint", name=jname, type="hinge", axis=(0, 0, 1),
                                         limited=False))
            body.add("geom", type="capsule", fromto=(*p0, *p1), size=(radius,), mass=mass,
                     group=3)
            body.add("geom", name=f"l{idx}_mesh", mesh=f"l{idx}", **visual)
            if idx == 0:
                body.add("geom", name="head_mesh", mesh="head", pos=_HEAD_POS, **visual)
        self._flange = body.add("site", name="flange", pos=(0, 0, _HAND_OFFSET),
                                quat=_quat((0.0, 0.0, np.pi / 2)), size=(0.01,), group=4)
        # The carriage: its origin is where the hand is at slide positions 0 (the task places it);
        # its own mass makes the moving total HAND_MASS (gripper base and pads included).
        carriage = self._mjcf_root.worldbody.add("body", name="carriage", gravcomp=1)
        self._hand_joints = [
            carriage.add("joint", name=f"hand_{a}", type="slide", axis=axis, limited=False)
            for a, axis in zip(HAND_AXES, np.eye(3).tolist(), strict=True)]
        carriage.add("inertial", pos=(0, 0, 0), mass=HAND_MASS - GRIPPER_BASE_MASS - 2 * PAD_MASS,
                     diaginertia=(1e-3, 1e-3, 1e-3))
        self._carriage = carriage
        self._hand = carriage.add("body", name="hand", quat=HAND_DOWN, gravcomp=1)
        # force = k (a - q) - d q', a the spring's set point: an integrator of ctrl, so the task
        # moves it along a continuous path with one ctrl per chunk (tabletop.Motion).
        self._hand_actuators = [
            self._mjcf_root.actuator.add(
                "general", name=f"{j.name}_act", joint=j, dyntype="integrator", actearly=True,
                gainprm=(HAND_STIFFNESS,), biastype="affine",
                biasprm=(0.0, -HAND_STIFFNESS, -HAND_DAMPING),
                forcelimited=True, forcerange=(-HAND_FORCE_LIMIT, HAND_FORCE_LIMIT))
            for j in self._hand_joints]
        hand = self._hand
        hand.add("geom", name="gripper_base", type="box", size=GRIPPER_BASE_HALF,
                 pos=(0, 0, GRIPPER_BASE_HALF[2]), mass=GRIPPER_BASE_MASS, contype=1, conaffinity=1,
                 friction=(HARD_FRICTION, 0.005, 0.0001), solref=objs.CONTACT_SOLREF,
                 solimp=objs.CONTACT_SOLIMP, rgba=(0.15, 0.15, 0.15, 1))
        finger_z = 2 * GRIPPER_BASE_HALF[2] + FINGER_HALF[2]
        self._fingers = []
        self._finger_geoms = []
        if not actuated_fingers:
            pusher = hand.add("body", name="pusher", pos=(0, 0, finger_z), gravcomp=1)
            self._finger_geoms.append(pusher.add(
                "geom", name="pusher", type="capsule",
                size=(PUSHER_RADIUS, FINGER_HALF[2] - PUSHER_RADIUS), mass=2 * PAD_MASS,
                contype=1, conaffinity=1, friction=(HARD_FRICTION, 0.01, 0.001), condim=4,
                solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP, rgba=(0.3, 0.3, 0.3, 1)))
        for side, sign in (("left", 1.0), ("right", -1.0)) if actuated_fingers else ():
            y = sign * (FINGER_GAP_CLOSED + FINGER_HALF[1])
            finger = hand.add("body", name=f"{side}_finger", pos=(0, y, finger_z), gravcomp=1)
            self._fingers.append(finger.add(
                "joint", name=f"{side}_finger_slide", type="slide", axis=(0, sign, 0),
                range=(0.0, FINGER_TRAVEL), damping=FINGER_DAMPING, armature=FINGER_ARMATURE,
                # A stiff, hard limit: a finger caught on a rack must not be pulled out of
                # its travel by the hand's controller.
                solreflimit=objs.CONTACT_SOLREF, solimplimit=(0.99, 0.999, 0.001)))
            self._finger_geoms.append(finger.add(
                "geom", name=f"{side}_finger_pad", type="box", size=FINGER_HALF, mass=PAD_MASS,
                contype=1, conaffinity=1, friction=(PAD_FRICTION, 0.01, 0.001), condim=4,
                solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP, rgba=(0.3, 0.3, 0.3, 1)))
        self._tip_site = hand.add("site", name="tip", pos=(0, 0, TIP_BELOW_HAND), size=(0.005,),
                                  rgba=(1, 1, 0, 0.5), group=4)
        self._finger_actuators = [
            self._mjcf_root.actuator.add("position", name=f"{j.name}_act", joint=j, kp=300.0,
                                         ctrlrange=(0.0, FINGER_TRAVEL), forcerange=(-40, 40))
            for j in self._fingers
        ]

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def joints(self) -> list:
        return self._joints

    @property
    def hand(self) -> mjcf.Element:
        return self._hand

    @property
    def carriage(self) -> mjcf.Element:
        """The body whose three slide joints move the hand (its pos: the hand at slides 0)."""
        return self._carriage

    @property
    def hand_joints(self) -> list:
        return self._hand_joints

    @property
    def hand_actuators(self) -> list:
        return self._hand_actuators

    @property
    def flange(self) -> mjcf.Element:
        """The arm's last link's hand frame, which `ArmPoser` puts onto the hand."""
        return self._flange

    @property
    def tip_site(self) -> mjcf.Element:
        return self._tip_site

    @property
    def finger_joints(self) -> list:
        return self._fingers

    @property
    def finger_actuators(self) -> list:
        return self._finger_actuators

    @property
    def collision_geoms(self) -> list:
        """Every geom of the robot that takes part in contacts."""
        return [self._mjcf_root.find("geom", "gripper_base"), *self._finger_geoms]


class ArmPoser:
    """Poses the (undriven) arm so that its flange holds the hand, by damped least squares.

    The arm only shows where a Sawyer's links would be: it carries no load and touches nothing,
    so posing it changes no other state (tests/test_envs.py). Warm-started from the current
    posture, which keeps the redundant joint where it was. Call it before anything reads the
    arm's poses (renders, recordings)."""

    def __init__(self, physics: mjcf.Physics, robot: Sawyer) -> None:
        m = physics.model.ptr
        self._model = m
        self._scratch = mujoco.MjData(m)
        joints = [physics.bind(j).element_id for j in robot.joints]
        self.qpos = np.array([m.jnt_qposadr[j] for j in joints])
        self._dofs = np.array([m.jnt_dofadr[j] for j in joints])
        self._low = np.array([row[3] for row in _JOINTS])
        self._high = np.array([row[4] for row in _JOINTS])
        self._site = physics.bind(robot.flange).element_id
        self._hand = physics.bind(robot.hand).element_id
        self._jac = np.zeros((6, m.nv))
        self._quat = np.zeros(4)
        self._error = np.zeros(6)
        self._rot = np.zeros(3)

    def solve(self, d: mujoco.MjData, start: np.ndarray | None = None) -> np.ndarray:
        """Arm joint angles putting the flange on the hand's pose in `d`, from `start` (default
        the arm's posture in `d`); `d` is not changed."""
        m, s = self._model, self._scratch
        s.qpos[:] = d.qpos
        if start is not None:
            s.qpos[self.qpos] = start
        target_pos, target_quat = d.xpos[self._hand].copy(), d.xquat[self._hand].copy()
        for _ in range(IK_ITERATIONS):
            mujoco.mj_kinematics(m, s)
            self._error[:3] = target_pos - s.site_xpos[self._site]
            mujoco.mju_mat2Quat(self._quat, s.site_xmat[self._site])
            mujoco.mju_subQuat(self._rot, target_quat, self._quat)     # in the flange frame
            self._error[3:] = s.site_xmat[self._site].reshape(3, 3) @ self._rot
            if np.abs(self._error).max() < IK_TOLERANCE:
                break
            mujoco.mj_comPos(m, s)          # the Jacobian reads the joint axes it computes
            mujoco.mj_jacSite(m, s, self._jac[:3], self._jac[3:], self._site)
            jac = self._jac[:, self._dofs]
            step = jac.T @ np.linalg.solve(jac @ jac.T + IK_DAMPING ** 2 * np.eye(6), self._error)
            s.qpos[self.qpos] = np.clip(s.qpos[self.qpos] + step, self._low, self._high)
        return s.qpos[self.qpos].copy()

    def pose(self, d: mujoco.MjData) -> None:
        """Put the arm onto the hand in `d` (and its link poses with it)."""
        d.qpos[self.qpos] = self.solve(d)
        d.qvel[self._dofs] = 0.0
        mujoco.mj_kinematics(self._model, d)
