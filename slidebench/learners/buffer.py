"""Uniform experience replay with packed, preallocated storage.

Every transition is one row of a float32 matrix [obs, action, reward, next_obs, discount] (plus an
int64 matrix for extra integer columns such as the skill index z), so that sampling a batch is one
`index_select` per matrix and a checkpoint is two arrays and two counters. The arrays are numpy
(fast row writes from the environment loop) shared with torch tensors (fast batched gathers).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

_CORE = ("obs", "action", "reward", "next_obs", "discount")


class ReplayBuffer:
    """Ring buffer of `capacity` transitions; the oldest are overwritten once it is full.

    `discount` is stored as 0 for a terminal transition and 1 otherwise (a time-limit truncation
    still bootstraps). `extra` names integer columns and their widths, e.g. {"skill": 1}; a
    width-1 column is returned as shape [B], wider ones as [B, width].
    """

    def __init__(
        self, capacity: int, obs_dim: int, act_dim: int, extra: Mapping[str, int] | None = None
    ) -> None:
        extra = dict(extra or {})
        if capacity < 1:
            raise ValueError(f"capacity must be positive, got {capacity}")
        clash = set(extra) & set(_CORE)
        if clash:
            raise ValueError(f"extra columns {sorted(clash)} clash with the core columns")
        self.capacity = capacity
        self.obs_dim = obs_dim
        self.act_dim = act_dim
        self.extra = extra
        widths = {"obs": obs_dim, "action": act_dim, "reward": 1, "next_obs": obs_dim,
                  "discount": 1}
        self._float_cols = _columns(widths)
        self._int_cols = _columns(extra)
        self._floats = np.zeros((capacity, sum(widths.values())), np.float32)
        self._ints = np.zeros((capacity, sum(extra.values())), np.int64)
        self._floats_t = torch.from_numpy(self._floats)
        self._ints_t = torch.from_numpy(self._ints)
        self._pos = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        **extra: int | np.ndarray,
    ) -> None:
        """Store one transition; `terminated` is true only for a real terminal state."""
        row = self._floats[self._pos]
        cols = self._float_cols
        row[cols["obs"]] = obs
        row[cols["action"]] = action
        row[cols["reward"]] = reward
        row[cols["next_obs"]] = next_obs
        row[cols["discount"]] = 0.0 if terminated else 1.0
        self._write_extra(np.array([self._pos]), extra)
        self._advance(1)

    def add_batch(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        **extra: np.ndarray,
    ) -> None:
        """Store n transitions given as arrays with a leading dimension n (e.g. vector envs)."""
        n = len(obs)
        if n > self.capacity:
            raise ValueError(f"batch of {n} exceeds the capacity {self.capacity}")
        rows = (self._pos + np.arange(n)) % self.capacity
        cols = self._float_cols
        self._floats[rows, cols["obs"]] = obs
        self._floats[rows, cols["action"]] = np.reshape(action, (n, self.act_dim))
        self._floats[rows, cols["reward"]] = np.reshape(reward, (n, 1))
        self._floats[rows, cols["next_obs"]] = next_obs
        self._floats[rows, cols["discount"]] = 1.0 - np.reshape(terminated, (n, 1)).astype(
            np.float32)
        self._write_extra(rows, extra)
        self._advance(n)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """`batch_size` transitions drawn uniformly with replacement, as CPU tensors."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.from_numpy(rng.integers(0, self._size, size=batch_size))
        floats = self._floats_t.index_select(0, idx)
        batch = {name: _column(floats, s) for name, s in self._float_cols.items()}
        if self._int_cols:
            ints = self._ints_t.index_select(0, idx)
            batch.update({name: _column(ints, s) for name, s in self._int_cols.items()})
        return batch

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume bit-exactly: the filled rows and the write position."""
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "extra": dict(self.extra),
            "floats": self._floats[:self._size].copy(),
            "ints": self._ints[:self._size].copy(),
            "pos": self._pos,
            "size": self._size,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a `state_dict` taken from a buffer with the same shapes."""
        mine = (self.capacity, self.obs_dim, self.act_dim, self.extra)
        theirs = (state["capacity"], state["obs_dim"], state["act_dim"], state["extra"])
        if mine != theirs:
            raise ValueError(f"replay shapes differ: buffer {mine}, state {theirs}")
        size = int(state["size"])
        self._floats[:size] = state["floats"]
        self._ints[:size] = state["ints"]
        self._floats[size:] = 0.0
        self._ints[size:] = 0
        self._pos = int(state["pos"])
        self._size = size

    def _write_extra(self, rows: np.ndarray, extra: Mapping[str, int | np.ndarray]) -> None:
        if set(extra) != set(self._int_cols):
            raise ValueError(
                f"expected extra columns {sorted(self._int_cols)}, got {sorted(extra)}")
        for name, value in extra.items():
            width = self.extra[name]
            self._ints[rows, self._int_cols[name]] = np.reshape(value, (len(rows), width))

    def _advance(self, n: int) -> None:
        self._pos = (self._pos + n) % self.capacity
        self._size = min(self._size + n, self.capacity)


def _columns(widths: Mapping[str, int]) -> dict[str, slice]:
    """Consecutive column slices for the named widths, in order."""
    out, start = {}, 0
    for name, width in widths.items():
        out[name] = slice(start, start + width)
        start += width
    return out


def _column(rows: torch.Tensor, cols: slice) -> torch.Tensor:
    """One named column of a gathered batch: [B] for width 1, [B, width] otherwise."""
    if cols.stop - cols.start == 1:
        return rows[:, cols.start]
    return rows[:, cols]
