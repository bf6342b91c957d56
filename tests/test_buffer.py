"""Replay buffer: stored values, discount semantics, ring overwrite, batch adds, exact resume."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from slidebench.learners.buffer import ReplayBuffer

OBS, ACT = 4, 2


def _transition(i: int) -> dict:
    """A transition whose every value encodes its index i."""
    return {"obs": np.full(OBS, i, np.float32), "action": np.full(ACT, -i, np.float32),
            "reward": float(10 * i), "next_obs": np.full(OBS, i + 0.5, np.float32)}


def _fill(buffer: ReplayBuffer, indices: range, **extra_of) -> None:
    for i in indices:
        buffer.add(**_transition(i), terminated=i % 3 == 0,
                   **{k: f(i) for k, f in extra_of.items()})


def test_sample_returns_stored_rows_with_shapes_and_dtypes() -> None:
    buffer = ReplayBuffer(10, OBS, ACT, extra={"skill": 1})
    _fill(buffer, range(6), skill=lambda i: i % 4)
    batch = buffer.sample(32, np.random.default_rng(0))
    assert {k: tuple(v.shape) for k, v in batch.items()} == {
        "obs": (32, OBS), "action": (32, ACT), "reward": (32,), "next_obs": (32, OBS),
        "discount": (32,), "skill": (32,)}
    assert batch["skill"].dtype == torch.int64 and batch["obs"].dtype == torch.float32
    i = batch["obs"][:, 0]
    torch.testing.assert_close(batch["action"][:, 1], -i)
    torch.testing.assert_close(batch["reward"], 10 * i)
    torch.testing.assert_close(batch["next_obs"][:, 0], i + 0.5)
    torch.testing.assert_close(batch["skill"], i.long() % 4)
    # Discount is 0 only for terminal transitions (here every third one).
    torch.testing.assert_close(batch["discount"], (i.long() % 3 != 0).float())
    assert set(i.long().tolist()) <= set(range(6))


def test_wide_extra_column_keeps_its_width() -> None:
    buffer = ReplayBuffer(4, OBS, ACT, extra={"pair": 2})
    _fill(buffer, range(3), pair=lambda i: np.array([i, 2 * i]))
    batch = buffer.sample(8, np.random.default_rng(0))
    assert batch["pair"].shape == (8, 2)
    torch.testing.assert_close(batch["pair"][:, 1], 2 * batch["pair"][:, 0])


def test_ring_buffer_overwrites_the_oldest() -> None:
    buffer = ReplayBuffer(5, OBS, ACT)
    _fill(buffer, range(8))
    assert len(buffer) == 5
    seen = buffer.sample(500, np.random.default_rng(0))["obs"][:, 0].long().unique().tolist()
    assert seen == [3, 4, 5, 6, 7]


def test_add_batch_equals_sequential_adds_across_the_wrap() -> None:
    one, many = ReplayBuffer(5, OBS, ACT, {"skill": 1}), ReplayBuffer(5, OBS, ACT, {"skill": 1})
    _fill(one, range(7), skill=lambda i: i)
    rows = [_transition(i) for i in range(7)]
    stacked = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    many.add_batch(**{k: v[:4] for k, v in stacked.items()},
                   terminated=np.arange(4) % 3 == 0, skill=np.arange(4))
    many.add_batch(**{k: v[4:] for k, v in stacked.items()},
                   terminated=np.arange(4, 7) % 3 == 0, skill=np.arange(4, 7))
    a, b = one.state_dict(), many.state_dict()
    np.testing.assert_array_equal(a["floats"], b["floats"])
    np.testing.assert_array_equal(a["ints"], b["ints"])
    assert (a["pos"], a["size"]) == (b["pos"], b["size"]) == (2, 5)


def test_state_dict_round_trip_resumes_exactly() -> None:
    buffer = ReplayBuffer(6, OBS, ACT, extra={"skill": 1})
    _fill(buffer, range(9), skill=lambda i: i % 2)
    saved = io.BytesIO()
    torch.save(buffer.state_dict(), saved)
    saved.seek(0)
    restored = ReplayBuffer(6, OBS, ACT, extra={"skill": 1})
    restored.load_state_dict(torch.load(saved, weights_only=False))
    for b in (buffer, restored):  # both continue identically, overwriting from the same place
        _fill(b, range(9, 12), skill=lambda i: i % 2)
    x = buffer.sample(64, np.random.default_rng(3))
    y = restored.sample(64, np.random.default_rng(3))
    for key in x:
        assert torch.equal(x[key], y[key]), key
    assert len(restored) == len(buffer) == 6


def test_misuse_is_rejected() -> None:
    buffer = ReplayBuffer(3, OBS, ACT, extra={"skill": 1})
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="extra columns"):
        buffer.add(**_transition(0), terminated=False)
    with pytest.raises(ValueError, match="clash"):
        ReplayBuffer(3, OBS, ACT, extra={"reward": 1})
    with pytest.raises(ValueError, match="shapes differ"):
        ReplayBuffer(4, OBS, ACT, extra={"skill": 1}).load_state_dict(buffer.state_dict())
