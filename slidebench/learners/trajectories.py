"""Whole episodes for SLIDE's task discriminator and task generator: a FIFO of recent ones.

Both learners train on complete trajectories tau = {(s_t, a_t, r_t, s_{t+1})} (paper, "Learning to
Generate Diverse Tasks"): q(z|tau) classifies them, and g(w|z) is scored by log q(z|tau) and the
discounted return of the episode that w produced. Episodes may end before the horizon T, so they are
stored padded to T steps with a step mask. Only recent episodes are kept (a FIFO) because both the
policy and the generator move: old episodes describe skills and task distributions that no longer
exist. Each episode also keeps the discriminator's verdict on it when it arrived, before q trained on
it (log q(z|tau) and whether q's guess was z): the generator is scored on those held-out verdicts,
never on episodes q has fitted.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import torch

from slidebench.envs.spec import Params

Trajectories = dict[str, torch.Tensor]
"""obs [B, T+1, flat_dim], actions [B, T, A], rewards [B, T], step_mask [B, T] (1 = valid step)."""


def discounted_return(rewards: np.ndarray, discount: float) -> float:
    """sum_t discount^t r_t over one episode's rewards (the feasibility term of SLIDE's J)."""
    rewards = np.asarray(rewards, np.float64)
    return float(np.sum(rewards * discount ** np.arange(len(rewards))))


@dataclass(frozen=True)
class EpisodeBatch:
    """B episodes: padded trajectories and, per episode, z, w, log g(w|z) when drawn, return, and
    the held-out discriminator verdict (log q(z|tau), guessed right) from before q trained on it."""

    trajectories: Trajectories
    z: torch.Tensor
    params: list[Params]
    generator_log_prob: torch.Tensor
    discounted_return: torch.Tensor
    log_q: torch.Tensor
    correct: torch.Tensor


class TrajectoryBuffer:
    """A ring buffer of the `capacity` most recent episodes, each padded to `horizon` steps."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, horizon: int) -> None:
        self.capacity, self.horizon = capacity, horizon
        self.obs = np.zeros((capacity, horizon + 1, obs_dim), np.float32)
        self.actions = np.zeros((capacity, horizon, act_dim), np.float32)
        self.rewards = np.zeros((capacity, horizon), np.float32)
        self.step_mask = np.zeros((capacity, horizon), np.float32)
        self.z = np.zeros(capacity, np.int64)
        self.generator_log_prob = np.zeros(capacity, np.float32)
        self.discounted_return = np.zeros(capacity, np.float32)
        self.log_q = np.zeros(capacity, np.float32)
        self.correct = np.zeros(capacity, np.float32)
        self.params: list[Params | None] = [None] * capacity
        self.next = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, z: int,
            params: Params, generator_log_prob: float, discounted_return: float) -> int:
        """Store one episode of t <= horizon steps: obs [t+1, obs_dim], actions [t, A], rewards [t];
        returns its slot, for `set_verdict`.

        The oldest episode is overwritten once the buffer is full. Padding is zero and masked.
        """
        steps = len(actions)
        if not (0 <= steps <= self.horizon and len(obs) == steps + 1 and len(rewards) == steps):
            raise ValueError(f"episode needs obs [t+1], actions [t], rewards [t] with t <= "
                             f"{self.horizon}; got {len(obs)}, {len(actions)}, {len(rewards)}")
        i = self.next
        self.obs[i] = 0.0
        self.actions[i] = 0.0
        self.rewards[i] = 0.0
        self.step_mask[i] = 0.0
        self.obs[i, :steps + 1] = obs
        self.actions[i, :steps] = actions
        self.rewards[i, :steps] = rewards
        self.step_mask[i, :steps] = 1.0
        self.z[i] = z
        self.params[i] = dict(params)
        self.generator_log_prob[i] = generator_log_prob
        self.discounted_return[i] = discounted_return
        self.log_q[i] = 0.0
        self.correct[i] = 0.0
        self.next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def set_verdict(self, slot: int, log_q: float, correct: bool) -> None:
        """Record the held-out discriminator verdict on the episode in `slot`."""
        self.log_q[slot] = log_q
        self.correct[slot] = float(correct)

    def recent(self, n: int) -> np.ndarray:
        """Slots of the min(n, size) most recent episodes, oldest first."""
        n = min(n, self.size)
        return (self.next - n + np.arange(n)) % self.capacity

    def sample(self, batch_size: int, rng: np.random.Generator) -> EpisodeBatch:
        """Uniform episodes from the buffer, without replacement while there are enough."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty TrajectoryBuffer")
        index = rng.choice(self.size, size=batch_size, replace=batch_size > self.size)
        return self.batch(index)

    def batch(self, index: np.ndarray) -> EpisodeBatch:
        """The episodes in these slots."""
        trajectories = {
            "obs": torch.from_numpy(self.obs[index]),
            "actions": torch.from_numpy(self.actions[index]),
            "rewards": torch.from_numpy(self.rewards[index]),
            "step_mask": torch.from_numpy(self.step_mask[index]),
        }
        return EpisodeBatch(
            trajectories=trajectories,
            z=torch.from_numpy(self.z[index]),
            params=[dict(cast(Params, self.params[i])) for i in index],   # filled slots
            generator_log_prob=torch.from_numpy(self.generator_log_prob[index]),
            discounted_return=torch.from_numpy(self.discounted_return[index]),
            log_q=torch.from_numpy(self.log_q[index]),
            correct=torch.from_numpy(self.correct[index]),
        )

    _ARRAYS = ("obs", "actions", "rewards", "step_mask", "z", "generator_log_prob",
               "discounted_return", "log_q", "correct")

    def state_dict(self) -> dict[str, Any]:
        """Copies of every stored field and the ring position."""
        state: dict[str, Any] = {name: getattr(self, name).copy() for name in self._ARRAYS}
        state.update(params=copy.deepcopy(self.params), next=self.next, size=self.size)
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        for name in self._ARRAYS:
            if state[name].shape != getattr(self, name).shape:
                raise ValueError(f"TrajectoryBuffer.{name}: shape {state[name].shape} does not "
                                 f"match {getattr(self, name).shape}")
            setattr(self, name, state[name].copy())
        self.params = copy.deepcopy(list(state["params"]))
        self.next, self.size = int(state["next"]), int(state["size"])
