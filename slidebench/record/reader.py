"""Reading recorded episodes back as numpy arrays, including from files cut short by a crash.

Files are read front to back with MCAP's stream reader (not through the summary index), so a
`.mcap.tmp` left by a killed run, or any file truncated mid-write, yields every episode that was
completely written before the cut, with a warning. Messages are decoded with the schemas embedded
in the file (mcap-protobuf-support), not with our Python classes, so the file is the contract.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from slidebench.record import schema


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: enough to copy it into another file unchanged."""

    topic: str
    log_time: int
    publish_time: int
    data: bytes


FILTERS = ("skill", "iteration", "phase", "evaluation", "index", "task", "family", "run", "method")


@dataclass(frozen=True)
class RecordedEpisode:
    """One recorded episode. T steps: obs and states have T + 1 rows (t = 0 .. T), the rest T."""

    path: Path
    ordinal: int                      # position within its file
    run: str
    method: str
    task: str                         # the environment it ran in (a family or a target task)
    family: str
    seed: int
    phase: str
    iteration: int
    evaluation: bool
    index: int
    params: dict[str, Any]            # task parameters w
    skill: int | None                 # the skill of every step when it never changes (pre-
                                      # training: z); None when it varies or there is none
    obs: dict[str, np.ndarray]        # key -> [T + 1, *shape]
    actions: np.ndarray               # [T, A]
    rewards: np.ndarray               # [T]
    discounts: np.ndarray             # [T]
    skills: np.ndarray                # [T] int, skill behind each action (-1: none)
    states: np.ndarray                # [T + 1, S] mj_getState(state_spec)
    times: np.ndarray                 # [T + 1] simulation time
    state_spec: int
    terminated: bool
    episode_return: float
    control_timestep: float
    metadata: dict[str, str] = field(default_factory=dict)   # the file's metadata record

    @property
    def steps(self) -> int:
        return len(self.actions)


class _Decoders:
    """Per-topic decoders built from the schemas embedded in one file."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self.by_topic: dict[str, Callable[[bytes], Any]] = {}

    def get(self, channel: Channel, schema_record: Schema | None) -> Callable[[bytes], Any]:
        decode = self.by_topic.get(channel.topic)
        if decode is None:
            decode = self._factory.decoder_for(channel.message_encoding, schema_record)
            if decode is None:
                raise ValueError(f"channel {channel.topic!r} is not protobuf-encoded")
            self.by_topic[channel.topic] = decode
        return decode


def _records(path: Path, warn: bool) -> Iterator[tuple[str, Any]]:
    """("metadata", dict) and ("message", (Channel, Schema | None, Message)) in file order; stops
    with a warning at a truncation or corruption."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    yield "message", (channel, schemas.get(channel.schema_id), record)
                elif isinstance(record, Metadata) and record.name == "slidebench":
                    yield "metadata", dict(record.metadata)
        except Exception as error:   # a cut anywhere: mid-record, mid-chunk, bad CRC or zstd frame
            if warn:
                warnings.warn(f"{path}: the file ends early or is damaged ({type(error).__name__}: "
                              f"{error}); reading the episodes before that point",
                              RuntimeWarning, stacklevel=3)


def raw_episodes(path: Path, warn: bool = True, decoders: _Decoders | None = None
                 ) -> Iterator[tuple[Any, list[RawMessage]]]:
    """(decoded /episode message, the episode's messages as stored) for each complete episode."""
    decoders = _Decoders() if decoders is None else decoders
    header: Any = None
    messages: list[RawMessage] = []
    steps = 0
    incomplete = 0

    def complete() -> bool:
        return header is not None and steps == header.steps + 1

    for kind, item in _records(Path(path), warn):
        if kind != "message":
            continue
        channel, schema_record, message = item
        if channel.topic == schema.EPISODE_TOPIC:
            if complete():
                yield header, messages
            elif header is not None:
                incomplete += 1
            header = decoders.get(channel, schema_record)(message.data)
            messages, steps = [], 0
        elif header is None:
            continue
        elif channel.topic == schema.STEP_TOPIC:
            decoders.get(channel, schema_record)
            steps += 1
        messages.append(RawMessage(channel.topic, message.log_time, message.publish_time,
                                   message.data))
    if complete():
        yield header, messages
    elif header is not None:
        incomplete += 1
    if incomplete and warn:
        warnings.warn(f"{path}: skipped {incomplete} incomplete episode(s)", RuntimeWarning,
                      stacklevel=2)


def _matches(value: Any, wanted: Any) -> bool:
    if isinstance(wanted, Collection) and not isinstance(wanted, str):
        return value in wanted
    return value == wanted


_MCAP_MAGIC = b"\x89MCAP0\r\n"
_PHASES = ("pretrain", "target")


def _files(path: Path) -> list[Path]:
    if path.is_dir():
        found = sorted({*path.rglob("*.mcap"), *path.rglob("*.mcap.tmp")})
        if not found:
            raise FileNotFoundError(f"no .mcap recordings under {path}")
    elif not path.is_file():
        raise FileNotFoundError(f"no recording at {path}")
    else:
        found = [path]
    for file in found:
        with open(file, "rb") as f:
            head = f.read(len(_MCAP_MAGIC))
        if not _MCAP_MAGIC.startswith(head):   # a shorter head is a file cut at its very start
            raise ValueError(f"{file}: not an MCAP recording (it starts with {head!r})")
    return found


def _check_filters(filters: dict[str, Any]) -> None:
    """TypeError for an unknown filter, ValueError for a phase no episode can have (a typo would
    otherwise match nothing, silently)."""
    unknown = sorted(set(filters) - set(FILTERS))
    if unknown:
        raise TypeError(f"unknown filter(s) {', '.join(unknown)}; allowed: {', '.join(FILTERS)}")
    if "phase" in filters:
        wanted = filters["phase"]
        values = wanted if isinstance(wanted, Collection) and not isinstance(wanted, str) else [wanted]
        bad = [v for v in values if v not in _PHASES]
        if bad:
            raise ValueError(f"phase: got {', '.join(map(repr, bad))}, expected "
                             f"{' or '.join(map(repr, _PHASES))} (evaluation episodes are phase "
                             "'target' with evaluation=True)")


def read_episodes(path: str | Path, **filters: Any) -> list[RecordedEpisode]:
    """Every complete episode in a recording file, or in all recordings under a directory (a run
    directory, or its `recordings/`), in file and then write order.

    Filters (a value, or a collection of accepted values): skill (`RecordedEpisode.skill`: the
    pre-training z), iteration, phase ("pretrain" | "target"), evaluation, index, task, family,
    run, method. A truncated file yields its complete episodes with a RuntimeWarning.
    """
    _check_filters(filters)
    episodes = []
    for file in _files(Path(path)):
        metadata: dict[str, str] = {}
        for kind, item in _records(file, warn=False):
            if kind == "metadata":
                metadata = item
                break
        version = metadata.get("format_version")
        if metadata and version != schema.FORMAT_VERSION:   # none: cut before it, no episodes
            raise ValueError(f"{file}: recording format version {version!r}; this checkout reads "
                             f"version {schema.FORMAT_VERSION!r} (record it again with this code)")
        decoders = _Decoders()
        for ordinal, (header, messages) in enumerate(raw_episodes(file, decoders=decoders)):
            skill = None if header.skill < 0 else int(header.skill)
            info = {"skill": skill, "iteration": header.iteration, "phase": header.phase,
                    "evaluation": header.evaluation, "index": header.index, "task": header.task,
                    "family": header.family, "run": header.run, "method": header.method}
            if not all(_matches(info[k], v) for k, v in filters.items()):
                continue
            episodes.append(_decode(file, ordinal, header, info, messages, metadata,
                                    decoders.by_topic[schema.STEP_TOPIC]))
    return episodes


def _decode(file: Path, ordinal: int, header: Any, info: dict[str, Any],
            messages: list[RawMessage], metadata: dict[str, str],
            decode_step: Callable[[bytes], Any]) -> RecordedEpisode:
    steps = [decode_step(m.data) for m in messages if m.topic == schema.STEP_TOPIC]
    flat = np.array([list(s.obs) for s in steps], dtype=np.float64)
    obs, offset = {}, 0
    for entry in header.obs_layout:
        shape = tuple(int(n) for n in entry.shape)
        size = int(np.prod(shape, dtype=int))
        obs[entry.name] = flat[:, offset:offset + size].reshape(len(steps), *shape)
        offset += size
    return RecordedEpisode(
        path=file, ordinal=ordinal, run=header.run, method=header.method, task=header.task,
        family=header.family, seed=int(header.seed), phase=header.phase,
        iteration=int(header.iteration), evaluation=bool(header.evaluation),
        index=int(header.index), params=json.loads(header.params_json), skill=info["skill"],
        obs=obs, actions=np.array([list(s.action) for s in steps[1:]], dtype=np.float64),
        rewards=np.array([s.reward for s in steps[1:]], dtype=np.float64),
        discounts=np.array([s.discount for s in steps[1:]], dtype=np.float64),
        skills=np.array([s.skill for s in steps[1:]], dtype=np.int64),
        states=np.array([list(s.state) for s in steps], dtype=np.float64),
        times=np.array([s.time for s in steps], dtype=np.float64),
        state_spec=int(header.state_spec), terminated=bool(header.terminated),
        episode_return=float(header.episode_return),
        control_timestep=float(header.control_timestep), metadata=metadata)
