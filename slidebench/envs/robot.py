"""The Sawyer arm as a composer entity, modelled from Rethink Robotics' published kinematics.

Why primitive geoms for the dynamics: the link lengths, joint axes, joint limits and link
masses below are the published Sawyer URDF values (`sawyer_description`), so the arm's reach and
posture match the real robot; hidden capsules (geom group 3) carry the link masses. The Sawyer's
look comes from Rethink's visual meshes as packaged by Meta-World (MIT, decimated; see
assets/sawyer/ORIGIN.md), expressed in the same URDF link frames, visual only and massless
(issue 14, item 8: a reader of a figure should see a Sawyer). No arm link collides: the hand is
driven by a mocap weld (a target end-effector pose, as in the paper's position control), so only
the gripper's geoms touch the world; this keeps each physics step cheap and makes the
end-effector motion independent of arm self-collisions, which the paper's controller does not
model either.
"""

from __future__ import annotations

from pathlib import Path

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

# Electric parallel gripper (our dimensions, close to Rethink's standard gripper).
GRIPPER_BASE_HALF = (0.025, 0.045, 0.02)
FINGER_HALF = (0.012, 0.006, 0.03)      # x (width), y (thickness), z (half length)
FINGER_TRAVEL = 0.04                    # each finger slides this far from the closed position
FINGER_GAP_CLOSED = 0.002               # half-gap between the fingers when closed
TIP_BELOW_HAND = 2 * GRIPPER_BASE_HALF[2] + 2 * FINGER_HALF[2]


def _quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) as a MuJoCo (w, x, y, z) quaternion."""
    x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()   # lower-case: extrinsic, as URDF
    return np.array([w, x, y, z])


class Sawyer(composer.Entity):
    """7-DoF Sawyer with a parallel gripper; `actuated_fingers=False` welds the fingers closed."""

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
        for idx, (jname, xyz, rpy, low, high, mass, (p0, p1), radius) in enumerate(_JOINTS):
            body = body.add("body", name=f"right_l{idx}", pos=xyz, quat=_quat(rpy), gravcomp=1)
            self._joints.append(body.add("joint", name=jname, type="hinge", axis=(0, 0, 1),
                                         range=(low, high)))
            body.add("geom", type="capsule", fromto=(*p0, *p1), size=(radius,), mass=mass,
                     group=3)
            body.add("geom", name=f"l{idx}_mesh", mesh=f"l{idx}", **visual)
            if idx == 0:
                body.add("geom", name="head_mesh", mesh="head", pos=_HEAD_POS, **visual)
        self._hand = body.add("body", name="hand", pos=(0, 0, _HAND_OFFSET),
                              quat=_quat((0.0, 0.0, np.pi / 2)), gravcomp=1)
        hand = self._hand
        hand.add("geom", name="gripper_base", type="box", size=GRIPPER_BASE_HALF,
                 pos=(0, 0, GRIPPER_BASE_HALF[2]), mass=0.3, contype=1, conaffinity=1,
                 solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP, rgba=(0.15, 0.15, 0.15, 1))
        finger_z = 2 * GRIPPER_BASE_HALF[2] + FINGER_HALF[2]
        self._fingers = []
        self._finger_geoms = []
        for side, sign in (("left", 1.0), ("right", -1.0)):
            y = sign * (FINGER_GAP_CLOSED + FINGER_HALF[1])
            finger = hand.add("body", name=f"{side}_finger", pos=(0, y, finger_z), gravcomp=1)
            if actuated_fingers:
                self._fingers.append(finger.add(
                    "joint", name=f"{side}_finger_slide", type="slide", axis=(0, sign, 0),
                    range=(0.0, FINGER_TRAVEL), damping=5.0, armature=0.01,
                    # A stiff, hard limit: a finger caught on a rack must not be pulled out of
                    # its travel by the hand's weld.
                    solreflimit=objs.CONTACT_SOLREF, solimplimit=(0.99, 0.999, 0.001)))
            self._finger_geoms.append(finger.add(
                "geom", name=f"{side}_finger_pad", type="box", size=FINGER_HALF, mass=0.05,
                contype=1, conaffinity=1, friction=(1.5, 0.01, 0.001), condim=4,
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
