"""The Foxglove view of a MuJoCo scene: every visible geom as a foxglove.SceneEntity primitive.

Each body is one entity. Bodies welded to the world (table, racks) and mocap bodies (destination
markers, fixed within an episode) are drawn in frame "world" once per episode; every moving body
(arm links, gripper, fingers, objects) is drawn once per episode in its own frame with
`frame_locked`, and moves through a foxglove.FrameTransforms message per step. Per step that is
one pose per moving body instead of one message per primitive, which keeps recording cheap.

Geoms map onto Foxglove primitives: box -> cube, sphere -> sphere, cylinder -> cylinder (both
along the geom's z axis), capsule -> cylinder plus two end spheres, plane -> a thin cube. Sizes
and colours are read at episode start, after the task has edited the model for its parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

WORLD = "world"
# MuJoCo's default visible geom groups (sites and group 4 are not), plus group 3: the arm's link
# capsules, hidden in renders behind the Sawyer meshes, which Foxglove's primitives cannot draw
FOXGLOVE_GROUPS = (0, 1, 2, 3)
_G = mujoco.mjtGeom
_BOX, _SPHERE, _CYLINDER, _CAPSULE, _PLANE = (int(t) for t in (
    _G.mjGEOM_BOX, _G.mjGEOM_SPHERE, _G.mjGEOM_CYLINDER, _G.mjGEOM_CAPSULE, _G.mjGEOM_PLANE))


def body_frame(model: mujoco.MjModel, body: int) -> str:
    """The Foxglove frame (and entity) name of a body."""
    return model.body(body).name or f"body{body}"


@dataclass(frozen=True)
class SceneLayout:
    """Which bodies move (get a transform per step) and which geoms are drawn, for one model."""

    moving_bodies: np.ndarray    # body ids, in /tf order
    frames: tuple[str, ...]      # their frame names

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SceneLayout:
        # Independent of colour: an object slot hidden (alpha 0) in one episode shows in the next.
        moving = [b for b in range(1, model.nbody)
                  if model.body_weldid[b] != 0 and model.body_mocapid[b] < 0
                  and _drawn_geoms(model, b, hidden_too=True)]
        return cls(np.array(moving, dtype=int), tuple(body_frame(model, b) for b in moving))


def _drawn_geoms(model: mujoco.MjModel, body: int, hidden_too: bool = False) -> list[int]:
    """A body's geoms that Foxglove draws: visible groups, a drawable type, and (unless
    `hidden_too`) not fully transparent at the moment."""
    start, count = model.body_geomadr[body], model.body_geomnum[body]
    if start < 0:
        return []
    return [g for g in range(start, start + count)
            if model.geom_group[g] in FOXGLOVE_GROUPS and (hidden_too or model.geom_rgba[g, 3] > 0)
            and int(model.geom_type[g]) in (_BOX, _SPHERE, _CYLINDER, _CAPSULE, _PLANE)]


def _timestamp(ns: int) -> Timestamp:
    stamp = Timestamp()
    stamp.FromNanoseconds(ns)
    return stamp


def _pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))


def _add_geom(entity: SceneEntity, model: mujoco.MjModel, g: int, pos: np.ndarray,
              quat: np.ndarray) -> None:
    """Append geom g, at `pos`/`quat` in the entity's frame, as Foxglove primitives."""
    r, gg, b, a = (float(v) for v in model.geom_rgba[g])
    color = Color(r=r, g=gg, b=b, a=a)
    size = model.geom_size[g]
    kind = int(model.geom_type[g])
    if kind == _BOX:
        entity.cubes.append(CubePrimitive(pose=_pose(pos, quat), color=color,
                                          size=Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2])))
    elif kind == _PLANE:
        sx, sy = (2 * size[0], 2 * size[1]) if size[0] > 0 else (10.0, 10.0)
        entity.cubes.append(CubePrimitive(pose=_pose(pos, quat), color=color,
                                          size=Vector3(x=sx, y=sy, z=1e-3)))
    elif kind == _SPHERE:
        d = 2 * size[0]
        entity.spheres.append(SpherePrimitive(pose=_pose(pos, quat), color=color,
                                              size=Vector3(x=d, y=d, z=d)))
    else:   # cylinder or capsule: radius size[0], half-length size[1] along the geom's z
        d, h = 2 * size[0], size[1]
        entity.cylinders.append(CylinderPrimitive(pose=_pose(pos, quat), color=color,
                                                  size=Vector3(x=d, y=d, z=2 * h),
                                                  bottom_scale=1.0, top_scale=1.0))
        if kind == _CAPSULE:
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            axis = rot.reshape(3, 3)[:, 2] * h
            for end in (pos + axis, pos - axis):
                entity.spheres.append(SpherePrimitive(pose=_pose(end, quat), color=color,
                                                      size=Vector3(x=d, y=d, z=d)))


def scene_update(model: mujoco.MjModel, data: mujoco.MjData, layout: SceneLayout,
                 stamp_ns: int) -> SceneUpdate:
    """The episode's first scene message: clear the previous episode, draw every visible geom."""
    stamp = _timestamp(stamp_ns)
    update = SceneUpdate(deletions=[SceneEntityDeletion(timestamp=stamp,
                                                        type=SceneEntityDeletion.Type.ALL)])
    moving = set(int(b) for b in layout.moving_bodies)
    for body in range(model.nbody):
        geoms = _drawn_geoms(model, body)
        if not geoms:
            continue
        local = body in moving
        entity = SceneEntity(timestamp=stamp, id=body_frame(model, body), frame_locked=local,
                             frame_id=body_frame(model, body) if local else WORLD)
        for g in geoms:
            if local:
                _add_geom(entity, model, g, model.geom_pos[g], model.geom_quat[g])
            else:
                quat = np.empty(4)
                mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
                _add_geom(entity, model, g, data.geom_xpos[g], quat)
        update.entities.append(entity)
    return update


class TransformEncoder:
    """Serialises the per-step foxglove.FrameTransforms of a layout's moving bodies.

    One message is built per layout and its fields are overwritten each step: ~4x faster than
    building the nested messages anew (~30 us against ~110 us for 13 bodies here).
    """

    def __init__(self, layout: SceneLayout) -> None:
        self._message = FrameTransforms()
        for frame in layout.frames:
            self._message.transforms.add(parent_frame_id=WORLD, child_frame_id=frame)

    def encode(self, xpos: np.ndarray, xquat: np.ndarray, stamp_ns: int) -> bytes:
        """world -> body transforms from [B, 3] positions and [B, 4] (w, x, y, z) quaternions."""
        seconds, nanos = divmod(int(stamp_ns), 1_000_000_000)
        for transform, p, q in zip(self._message.transforms, xpos.tolist(), xquat.tolist(),
                                   strict=True):
            transform.timestamp.seconds, transform.timestamp.nanos = seconds, nanos
            v = transform.translation
            v.x, v.y, v.z = p
            r = transform.rotation
            r.w, r.x, r.y, r.z = q
        return self._message.SerializeToString()
