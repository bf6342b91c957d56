"""The recording's message types and channels: our own protobuf messages plus Foxglove's schemas.

Why protobuf, and why descriptors built here in Python instead of a compiled .proto: protobuf
through mcap-protobuf-support writes ~4x more steps per second than JSON, stores float64 arrays
exactly, and embeds each type's FileDescriptorSet in the MCAP file, so any MCAP tool (Foxglove,
`mcap cat`, our reader) decodes the file from the file alone. Building the FileDescriptorProto in
Python gives the same embedded schema without a protoc step or generated code in the repository.
The scene uses Foxglove's own published types (foxglove-schemas-protobuf) so Foxglove's 3D panel
draws it without any configuration.

Channels (one MCAP file holds many episodes; all messages of an episode are contiguous and end
with a chunk boundary):
  /episode     slidebench.Episode        one per episode, written first: identity, task parameters,
                                         skill, return, observation layout, physics-state layout
  /step        slidebench.Step           one per timestep t = 0..T: observation and physics state
                                         at t, and the action, reward, discount and skill that led
                                         to it (t = 0 has no action)
  /scene       foxglove.SceneUpdate      one per episode at t = 0: every visible geom as a
                                         primitive, fixed geoms in frame "world", moving bodies
                                         in their own body frame (frame_locked)
  /tf          foxglove.FrameTransforms  one per timestep: world -> body pose of every moving body
"""

from __future__ import annotations

from typing import Any

import mujoco
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

FORMAT_VERSION = "1"
"""The recordings' layout version (file metadata `format_version`); the reader refuses others."""
EPISODE_TOPIC = "/episode"
STEP_TOPIC = "/step"
SCENE_TOPIC = "/scene"
TF_TOPIC = "/tf"
TOPICS = (EPISODE_TOPIC, STEP_TOPIC, SCENE_TOPIC, TF_TOPIC)

# What `mj_getState` stores per step: time, qpos, qvel, act, history and plugin state (MuJoCo's
# "full physics"), plus the inputs that move the scene without being physics state: the actuator
# controls (the hand's and the fingers') and the mocap bodies (the destination markers). The applied-force
# fields (qfrc/xfrc_applied, 240 numbers here) are always zero in these tasks and are left out.
STATE_SPEC = int(mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_CTRL
                 | mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT)

_F = descriptor_pb2.FieldDescriptorProto
_FIELDS: dict[str, tuple[tuple[str, int | str, str], ...]] = {
    # (name, protobuf type or message name, "repeated" or "") in field-number order
    "Field": (("name", _F.TYPE_STRING, ""), ("shape", _F.TYPE_UINT32, "repeated")),
    "Episode": (
        ("episode", _F.TYPE_UINT32, ""),          # ordinal of the episode within this file
        ("run", _F.TYPE_STRING, ""),              # method/task/seed<seed>
        ("method", _F.TYPE_STRING, ""),
        ("task", _F.TYPE_STRING, ""),             # the environment: a family or a target task
        ("family", _F.TYPE_STRING, ""),
        ("seed", _F.TYPE_INT64, ""),
        ("phase", _F.TYPE_STRING, ""),            # pretrain | target
        ("iteration", _F.TYPE_INT64, ""),         # iterations of the phase done before it
        ("evaluation", _F.TYPE_BOOL, ""),
        ("index", _F.TYPE_INT64, ""),             # episode number (training) or evaluation round
        ("params_json", _F.TYPE_STRING, ""),      # task parameters w as a JSON object
        ("skill", _F.TYPE_INT32, ""),             # skill of every step (pre-training z); -1: varies
        ("steps", _F.TYPE_UINT32, ""),
        ("episode_return", _F.TYPE_DOUBLE, ""),
        ("terminated", _F.TYPE_BOOL, ""),
        ("obs_layout", "Field", "repeated"),       # observation keys and shapes, in /step order
        ("state_spec", _F.TYPE_UINT32, ""),       # mujoco.mjtState bits of /step.state
        ("state_size", _F.TYPE_UINT32, ""),
        ("control_timestep", _F.TYPE_DOUBLE, ""),
        ("wall_time_ns", _F.TYPE_INT64, ""),      # when the episode finished
    ),
    "Step": (
        ("episode", _F.TYPE_UINT32, ""),
        ("t", _F.TYPE_UINT32, ""),
        ("time", _F.TYPE_DOUBLE, ""),             # simulation time
        ("obs", _F.TYPE_DOUBLE, "repeated"),      # observation at t, flattened in obs_layout order
        ("action", _F.TYPE_DOUBLE, "repeated"),   # action that led to t (empty at t = 0)
        ("reward", _F.TYPE_DOUBLE, ""),
        ("discount", _F.TYPE_DOUBLE, ""),
        ("skill", _F.TYPE_INT32, ""),             # skill behind the action (-1: none, t = 0)
        ("state", _F.TYPE_DOUBLE, "repeated"),    # mj_getState(state_spec) at t
    ),
}


def _build() -> dict[str, Any]:
    proto = descriptor_pb2.FileDescriptorProto(name="slidebench/record.proto", package="slidebench",
                                               syntax="proto3")
    for message, fields in _FIELDS.items():
        msg = proto.message_type.add(name=message)
        for number, (name, kind, label) in enumerate(fields, start=1):
            field = msg.field.add(name=name, number=number,
                                  label=_F.LABEL_REPEATED if label else _F.LABEL_OPTIONAL)
            if isinstance(kind, str):
                field.type, field.type_name = _F.TYPE_MESSAGE, f".slidebench.{kind}"
            else:
                field.type = kind
    pool = descriptor_pool.DescriptorPool()
    pool.Add(proto)
    return {name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"slidebench.{name}"))
            for name in _FIELDS}


_CLASSES = _build()
Episode = _CLASSES["Episode"]
Step = _CLASSES["Step"]
MESSAGE_TYPES: dict[str, Any] = {EPISODE_TOPIC: Episode, STEP_TOPIC: Step,
                                 SCENE_TOPIC: SceneUpdate, TF_TOPIC: FrameTransforms}
