"""Recording episodes to MCAP: the file writer and the loop observer that decides what to record.

What is recorded (`Recorder`, an `EpisodeObserver` of slidebench/loop.py):
  - every target-stage evaluation episode, one file per evaluation round:
    `recordings/eval-<iteration>.mcap`;
  - during pre-training, sample windows of `window` iterations that end at the end of
    pre-training and every `every` iterations before it (so the last window shows the finished
    skills); in each window at most `per_skill` episodes of each skill z are kept, one file per
    window: `recordings/pretrain-<first iteration of the window>.mcap`.
Target-stage training episodes are not recorded.

How (see schema.py for the channels): an episode is buffered while it runs (a state copy per step)
and written when it ends, as one zstd-compressed chunk followed by a flush, so a killed process
loses at most the episode in flight. A file is written as `<name>.mcap.tmp` and renamed to
`<name>.mcap` when its round or window is over (`.mcap` files are complete, with MCAP's summary and
index; a `.tmp` left behind is a crashed run and is still readable).

Resuming (slidebench/run.py restarts from checkpoint.pt, at an episode boundary, and repeats the
episodes after it exactly): when the recorder enters a round or window whose file already exists
(finished or `.tmp`), it keeps the episodes of that file that precede the resumed episode and drops
the rest, which the resumed run records again. Evaluation rounds are never split by a checkpoint,
so their files are rewritten whole. No episode is ever recorded twice.
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import dm_env
import mujoco
import numpy as np
from mcap.well_known import MessageEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema

from slidebench.core import EpisodeContext
from slidebench.envs.tabletop import TabletopEnvironment
from slidebench.record import schema
from slidebench.record.reader import RawMessage, raw_episodes
from slidebench.record.scene import SceneLayout, TransformEncoder, scene_update

CHUNK_SIZE = 8 << 20          # larger than any episode: each episode is exactly one chunk
EPISODE_GAP_NS = 1_000_000_000   # timeline gap between consecutive episodes of a file
START_NS = 1_000_000_000      # first episode of a file starts at t = 1 s


@dataclass(frozen=True)
class RunInfo:
    """The identity of the run written into every episode."""

    method: str
    task: str          # the target task
    family: str
    seed: int

    @property
    def run(self) -> str:
        return f"{self.method}/{self.task}/seed{self.seed}"


class RecordFile:
    """One MCAP file of episodes, written to `<path>.tmp` and renamed to `path` by `close`."""

    def __init__(self, path: Path, metadata: Mapping[str, str]) -> None:
        self.path = path
        self.tmp = path.with_name(path.name + ".tmp")
        path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: BinaryIO = open(self.tmp, "wb")  # noqa: SIM115 (open until close())
        self._writer = McapWriter(self._stream, chunk_size=CHUNK_SIZE,
                                  compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"slidebench-record/{schema.FORMAT_VERSION}")
        self._channels = {}
        for topic in schema.TOPICS:
            schema_id = register_schema(self._writer, schema.MESSAGE_TYPES[topic])
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=MessageEncoding.Protobuf, schema_id=schema_id)
        self._writer.add_metadata("slidebench", dict(metadata))
        self.episodes = 0
        self.next_start_ns = START_NS
        self.bytes_written = 0

    def write_episode(self, messages: list[RawMessage]) -> None:
        """Append one episode's messages (its /episode message first) as one flushed chunk."""
        for m in messages:
            self._writer.add_message(channel_id=self._channels[m.topic], log_time=m.log_time,
                                     data=m.data, publish_time=m.publish_time)
        self._writer.flush()
        self.episodes += 1
        self.next_start_ns = max(m.log_time for m in messages) + EPISODE_GAP_NS
        self.bytes_written = self._stream.tell()

    def close(self) -> None:
        """Write the summary and index, sync, and move the file to its final name."""
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        os.replace(self.tmp, self.path)


class _Capture:
    """The buffered rows of the episode in flight."""

    def __init__(self, env: TabletopEnvironment, context: EpisodeContext, task: str,
                 layout: SceneLayout, timestep: dm_env.TimeStep) -> None:
        self.env, self.context, self.task, self.layout = env, context, task, layout
        physics = env.physics
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self.params = dict(env.task.params)
        self.obs_keys = tuple(timestep.observation)
        self.obs_shapes = tuple(np.shape(timestep.observation[k]) for k in self.obs_keys)
        self.state_size = mujoco.mj_stateSize(self.model, schema.STATE_SPEC)
        self.control_timestep = float(env.control_timestep())
        self.obs: list[np.ndarray] = []
        self.states: list[np.ndarray] = []
        self.times: list[float] = []
        self.xpos: list[np.ndarray] = []
        self.xquat: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.discounts: list[float] = []
        self.skills: list[int] = []
        self.add(timestep)

    def add(self, timestep: dm_env.TimeStep) -> None:
        obs = timestep.observation
        self.obs.append(np.concatenate([np.asarray(obs[k], np.float64).ravel()
                                        for k in self.obs_keys]))
        self.env.task.pose_arm(self.env.physics)    # the arm is posed for the eye only
        state = np.empty(self.state_size)
        mujoco.mj_getState(self.model, self.data, state, schema.STATE_SPEC)
        self.states.append(state)
        self.times.append(float(self.data.time))
        self.xpos.append(self.data.xpos[self.layout.moving_bodies].copy())
        self.xquat.append(self.data.xquat[self.layout.moving_bodies].copy())

    def episode_skill(self) -> int:
        """z of a pre-training episode (its skill never changes); -1 in the target stage (pi_h
        picks a skill every step, even if greedy evaluation keeps picking one) or without skills."""
        distinct = set(self.skills)
        return self.skills[0] if self.context.phase == "pretrain" and len(distinct) == 1 else -1

    def encode(self, run: RunInfo, ordinal: int, start_ns: int,
               transforms: TransformEncoder) -> list[RawMessage]:
        """All messages of the episode: /episode, /scene, then /step and /tf per timestep."""
        c = self.context
        header = schema.Episode(
            episode=ordinal, run=run.run, method=run.method, task=self.task, family=run.family,
            seed=run.seed, phase=c.phase, iteration=c.iteration, evaluation=c.evaluation,
            index=c.index, params_json=json.dumps(self.params, default=float),
            skill=self.episode_skill(), steps=len(self.actions),
            episode_return=float(np.sum(self.rewards)),
            terminated=bool(self.discounts and self.discounts[-1] == 0.0),
            obs_layout=[{"name": k, "shape": list(s)} for k, s in zip(self.obs_keys,
                                                                       self.obs_shapes, strict=True)],
            state_spec=schema.STATE_SPEC, state_size=self.state_size,
            control_timestep=self.control_timestep, wall_time_ns=time.time_ns())
        t0 = self.times[0]
        stamps = [start_ns + round((t - t0) * 1e9) for t in self.times]
        # Drawn now, at the end: sizes and colours are the episode's, fixed bodies have not moved
        # and the moving ones are drawn in their own frames, posed by /tf at each step.
        scene = scene_update(self.model, self.data, self.layout, start_ns).SerializeToString()
        messages = [RawMessage(schema.EPISODE_TOPIC, start_ns, start_ns, header.SerializeToString()),
                    RawMessage(schema.SCENE_TOPIC, start_ns, start_ns, scene)]
        for t, stamp in enumerate(stamps):
            step = schema.Step(episode=ordinal, t=t, time=self.times[t], obs=self.obs[t].tolist(),
                               state=self.states[t].tolist(), skill=-1, discount=1.0)
            if t > 0:
                step.action.extend(self.actions[t - 1].tolist())
                step.reward, step.discount = self.rewards[t - 1], self.discounts[t - 1]
                step.skill = self.skills[t - 1]
            messages.append(RawMessage(schema.STEP_TOPIC, stamp, stamp, step.SerializeToString()))
            messages.append(RawMessage(schema.TF_TOPIC, stamp, stamp,
                                       transforms.encode(self.xpos[t], self.xquat[t], stamp)))
        return messages


@dataclass(frozen=True)
class Schedule:
    """Which episodes are recorded.

    Pre-training: `every` iterations between the ends of consecutive sample windows (0: no
    pre-training samples); `window` iterations per window (at most `every`); `per_skill` episodes
    kept per skill z and window. The last window ends at the end of pre-training
    (`pretrain_iters`). Evaluation: the first `eval_episodes` episodes of every round (None: all).
    """

    pretrain_iters: int
    every: int
    window: int = 4000
    per_skill: int = 2
    eval_episodes: int | None = None

    def window_start(self, iteration: int) -> int | None:
        """The first iteration of the sample window holding an episode that starts at
        `iteration`, or None when the episode is outside every window."""
        if self.every <= 0 or not 0 <= iteration < self.pretrain_iters:
            return None
        j = (self.pretrain_iters - 1 - iteration) // self.every
        end = self.pretrain_iters - j * self.every
        start = max(0, end - min(self.window, self.every))
        return start if iteration >= start else None


class Recorder:
    """Records the loop's episodes to MCAP files under `directory` (see the module docstring).

    Pass it to `Loop(..., observers=[recorder])` and call `close()` when the run is done (an
    unclosed recorder leaves its last file as `.tmp`, which readers still accept).
    """

    def __init__(self, directory: Path, run: RunInfo, schedule: Schedule) -> None:
        self.directory = Path(directory)
        self.run = run
        self.schedule = schedule
        self._file: RecordFile | None = None
        self._key: tuple[str, int] | None = None
        self._path: Path | None = None
        self._carry: list[list[RawMessage]] = []
        self._counts: Counter[int] = Counter()
        self._recorded = 0                    # episodes in the current file
        self._capture: _Capture | None = None
        self._layouts: dict[int, tuple[mujoco.MjModel, SceneLayout, TransformEncoder]] = {}
        self.episodes_written = 0
        self.steps_written = 0

    # ----- EpisodeObserver ------------------------------------------------------------------
    def on_episode_start(self, env: TabletopEnvironment, context: EpisodeContext,
                         timestep: dm_env.TimeStep) -> None:
        key = self._key_of(context)
        if key != self._key:
            self._enter(key, context)
        self._capture = None
        if key is None:
            return
        limit = self.schedule.eval_episodes
        if key[0] == "eval" and limit is not None and self._recorded >= limit:
            return
        task = self.run.task if context.phase == "target" else self.run.family
        _, layout, _ = self._layout(env)
        self._capture = _Capture(env, context, task, layout, timestep)

    def on_step(self, env: TabletopEnvironment, action: np.ndarray, skill: int | None,
                timestep: dm_env.TimeStep) -> None:
        capture = self._capture
        if capture is None:
            return
        z = -1 if skill is None else int(skill)
        if (not capture.actions and capture.context.phase == "pretrain"
                and self._counts[z] >= self.schedule.per_skill):
            self._capture = None     # this skill already has its samples in this window
            return
        capture.actions.append(np.asarray(action, np.float64).ravel().copy())
        capture.rewards.append(float(timestep.reward))
        capture.discounts.append(float(timestep.discount))
        capture.skills.append(z)
        capture.add(timestep)

    def on_episode_end(self, env: TabletopEnvironment) -> None:
        capture, self._capture = self._capture, None
        if capture is None or not capture.actions:
            return
        file = self._open()
        _, _, transforms = self._layout(env)
        file.write_episode(capture.encode(self.run, file.episodes, file.next_start_ns, transforms))
        self._counts[capture.episode_skill()] += 1
        self._recorded += 1
        self.episodes_written += 1
        self.steps_written += len(capture.actions)

    # ----- files ----------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the open file (rename it to its final name)."""
        self._enter(None, None)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _key_of(self, context: EpisodeContext) -> tuple[str, int] | None:
        if context.phase == "target":
            return ("eval", context.iteration) if context.evaluation else None
        start = self.schedule.window_start(context.iteration)
        return None if start is None else ("pretrain", start)

    def _enter(self, key: tuple[str, int] | None, context: EpisodeContext | None) -> None:
        """Finish the current file; prepare the one of `key` (keeping the episodes of an existing
        file that precede `context`, when resuming)."""
        if self._file is not None:
            self._file.close()
        self._file, self._key, self._path, self._carry = None, key, None, []
        self._counts, self._recorded = Counter(), 0
        if key is None or context is None:
            return
        self._path = self.directory / f"{key[0]}-{key[1]:08d}.mcap"
        tmp = self._path.with_name(self._path.name + ".tmp")
        resume = self._path.with_name(self._path.name + ".resume")
        if tmp.is_file() and not resume.is_file():
            # an unfinished file may be the only copy of its episodes: moved aside, since the
            # new file is written to the .tmp name (a kill while copying leaves it to read again)
            os.replace(tmp, resume)
        stale = [p for p in (self._path, resume) if p.is_file()]
        if stale:
            for header, messages in raw_episodes(stale[0], warn=False):
                if header.phase == context.phase and header.iteration < context.iteration:
                    self._carry.append(messages)
                    self._counts[header.skill] += 1
                    self._recorded += 1
        if self._carry:
            self._open()     # the .tmp now holds the kept episodes, before anything is deleted
        for old in (tmp, resume, self._path):
            if old.is_file() and not (old == tmp and self._file is not None):
                old.unlink()

    def _open(self) -> RecordFile:
        if self._file is None:
            assert self._path is not None and self._key is not None
            kind, iteration = self._key
            self._file = RecordFile(self._path, {
                "format_version": schema.FORMAT_VERSION, "run": self.run.run, "method": self.run.method,
                "task": self.run.task, "family": self.run.family, "seed": str(self.run.seed),
                "kind": kind, "iteration": str(iteration),
                "state_spec": str(schema.STATE_SPEC), "mujoco": mujoco.__version__,
                "schedule": json.dumps(vars(self.schedule))})
            for messages in self._carry:
                self._file.write_episode(messages)
            self._carry = []
        return self._file

    def _layout(self, env: TabletopEnvironment) -> tuple[mujoco.MjModel, SceneLayout,
                                                         TransformEncoder]:
        model = env.physics.model.ptr
        cached = self._layouts.get(id(model))
        if cached is None or cached[0] is not model:
            layout = SceneLayout.of(model)
            cached = self._layouts[id(model)] = (model, layout, TransformEncoder(layout))
        return cached


def recorder_from_config(run_dir: Path, cfg: Mapping[str, Any], family: str,
                         pretrain_iters: int) -> Recorder | None:
    """The run's recorder from its config keys `record`, `record_pretrain_every` and
    `record_eval_episodes` (see conf/run.yaml; `slidebench.run.RunConfig` has checked them), or
    None when recording is off."""
    if not cfg["record"]:
        return None
    return Recorder(run_dir / "recordings",
                    RunInfo(cfg["method"]["name"], cfg["task"], family, int(cfg["seed"])),
                    Schedule(pretrain_iters, cfg["record_pretrain_every"],
                             eval_episodes=cfg["record_eval_episodes"]))
