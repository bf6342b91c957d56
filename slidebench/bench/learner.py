"""`python -m slidebench.bench learner`: SAC and DQN update throughput against stable-baselines3.

The target (issue): SAC gradient updates/s at batch 128 with 64-unit networks at least 3x
stable-baselines3's SAC on identical networks, measured side by side in one run. Every contender
samples its own replay buffer of random transitions in PushEnv's layout (gripper 3, 3 object
slots x 8 features, 3-D actions) and runs on one torch thread. Rounds are interleaved, so a
neighbour's load hits every contender alike, and each row reports its best round (wall clock)
and its CPU-time rate.

Identical networks: SB3 gets our `ObjectCentricEncoder` as its features extractor and
`net_arch=[64, 64]`, with separate actor and critic extractors. SB3's twin critics share one
extractor, where ours have one each, so SB3 does less work per update than we do (the ratio is
conservative). SB3's DQN is plain DQN (no online forward pass on s') with gradient clipping;
ours is Double DQN.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from slidebench.core import ObsLayout
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.dqn import DQNConfig, DQNLearner
from slidebench.learners.nets import ObjectCentricEncoder
from slidebench.learners.sac import SACConfig, SACLearner

LAYOUT = ObsLayout(gripper_dim=3, n_slots=3, object_dim=8)
"""PushEnv's observation layout."""
ACT_DIM = 3
BATCH = 128
HIDDEN = 64
TARGET_SAC_RATIO = 3.0
_REPLAY_SIZE = 10_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `python -m slidebench.bench learner`."""
    parser.add_argument("--updates", type=int, default=200,
                        help="timed updates per contender and round (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=5,
                        help="interleaved timing rounds; the best is reported "
                             "(default: %(default)s)")
    parser.add_argument("--dqn-actions", type=int, default=64,
                        help="skills the DQN chooses among (default: %(default)s)")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled learners")
    parser.add_argument("--no-sb3", action="store_true", help="skip stable-baselines3")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace | Sequence[str] | None = None) -> dict[str, Any]:
    """Run the learner benchmark, print its table and return the numbers (JSON-serialisable).

    `args` is the parsed namespace (from `python -m slidebench.bench`) or a list of strings.
    """
    if not isinstance(args, argparse.Namespace):
        parser = argparse.ArgumentParser(prog="python -m slidebench.bench learner")
        add_arguments(parser)
        args = parser.parse_args(list(args or []))
    torch.set_num_threads(1)
    contenders: dict[str, _Contender] = {}
    notes: dict[str, str] = {}
    for name, make in _contender_factories(args).items():
        try:
            contenders[name] = make()
        except _Unavailable as reason:
            notes[name] = str(reason)
    _time_rounds(contenders, args.updates, args.rounds)
    rows = {name: c.row() for name, c in contenders.items()}
    rows.update({name: {"note": note} for name, note in notes.items()})
    ratios = _ratios(rows)
    results = {
        "machine": {"cpus": os.cpu_count(), "loadavg_1min": os.getloadavg()[0],
                    "torch": torch.__version__, "torch_threads": torch.get_num_threads()},
        "setup": {"batch": BATCH, "hidden": HIDDEN, "layout": LAYOUT.__dict__,
                  "act_dim": ACT_DIM, "dqn_actions": args.dqn_actions,
                  "updates_per_round": args.updates, "rounds": args.rounds},
        "rows": rows,
        "ratios": ratios,
        "target": {"sac_compiled_over_sb3": TARGET_SAC_RATIO,
                   "met": (ratios["sac_compiled_over_sb3"] >= TARGET_SAC_RATIO
                           if "sac_compiled_over_sb3" in ratios else None)},
    }
    _print_table(results)
    return results


class _Unavailable(Exception):
    """A contender that cannot run here (e.g. stable-baselines3 not installed)."""


class _Contender:
    """Something that runs n gradient updates (replay sampling included) when asked."""

    def __init__(self, updates: Callable[[int], None], compile_s: float | None = None,
                 compiled: bool | None = None) -> None:
        self.updates = updates
        self.compile_s = compile_s
        self.compiled = compiled
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def time(self, n: int) -> None:
        wall, cpu = time.perf_counter(), time.thread_time()
        self.updates(n)
        self.wall.append(n / (time.perf_counter() - wall))
        self.cpu.append(n / (time.thread_time() - cpu))

    def row(self) -> dict[str, Any]:
        row: dict[str, Any] = {"updates_per_s": max(self.wall),
                               "updates_per_s_median": float(np.median(self.wall)),
                               "updates_per_cpu_s": max(self.cpu)}
        if self.compile_s is not None:
            row["compile_s"] = self.compile_s
            row["compiled"] = self.compiled
        return row


def _time_rounds(contenders: dict[str, _Contender], updates: int, rounds: int) -> None:
    for c in contenders.values():  # warm-up: caches, allocator, first-call paths
        c.updates(10)
    for _ in range(rounds):
        for c in contenders.values():
            c.time(updates)


def _contender_factories(args: argparse.Namespace) -> dict[str, Callable[[], _Contender]]:
    k, seed = args.dqn_actions, args.seed
    sac = SACConfig(hidden=HIDDEN, batch_size=BATCH)
    dqn = DQNConfig(hidden=HIDDEN, batch_size=BATCH)
    factories: dict[str, Callable[[], _Contender]] = {
        "sac_eager": lambda: _ours(SACLearner(LAYOUT, ACT_DIM, 0, sac, seed), ACT_DIM, 0, seed)}
    if not args.no_compile:
        factories["sac_compiled"] = lambda: _ours(
            SACLearner(LAYOUT, ACT_DIM, 0, SACConfig(hidden=HIDDEN, batch_size=BATCH,
                                                     compile=True), seed), ACT_DIM, 0, seed)
    if not args.no_sb3:
        factories["sb3_sac"] = lambda: _sb3("sac", 0, seed)
    factories["dqn_eager"] = lambda: _ours(DQNLearner(LAYOUT, k, dqn, seed), 1, k, seed)
    if not args.no_compile:
        factories["dqn_compiled"] = lambda: _ours(
            DQNLearner(LAYOUT, k, DQNConfig(hidden=HIDDEN, batch_size=BATCH, compile=True),
                       seed), 1, k, seed)
    if not args.no_sb3:
        factories["sb3_dqn"] = lambda: _sb3("dqn", k, seed)
    return factories


def _random_transitions(act_dim: int, n_actions: int, seed: int) -> dict[str, np.ndarray]:
    """Random transitions with all object slots present (the encoder's full workload)."""
    rng = np.random.default_rng(seed)
    n = _REPLAY_SIZE
    obs = rng.standard_normal((n + 1, LAYOUT.flat_dim)).astype(np.float32)
    obs[:, -LAYOUT.n_slots:] = 1.0
    if n_actions:
        action = rng.integers(n_actions, size=(n, act_dim)).astype(np.float32)
    else:
        action = rng.uniform(-1, 1, (n, act_dim)).astype(np.float32)
    return {"obs": obs[:-1], "action": action, "reward": rng.standard_normal(n) * 0.1,
            "next_obs": obs[1:], "terminated": rng.random(n) < 0.02}


def _ours(learner: SACLearner | DQNLearner, act_dim: int, n_actions: int, seed: int
          ) -> _Contender:
    """Our learner on our replay buffer; the first update (compiling, if asked) is timed."""
    replay = ReplayBuffer(_REPLAY_SIZE, LAYOUT.flat_dim, act_dim)
    replay.add_batch(**_random_transitions(act_dim, n_actions, seed))
    rng = np.random.default_rng(seed)

    def updates(n: int) -> None:
        for _ in range(n):
            learner.update(replay.sample(BATCH, rng))

    start = time.perf_counter()
    updates(1)
    compile_s = time.perf_counter() - start if learner.cfg.compile else None
    return _Contender(updates, compile_s, learner.compiled if learner.cfg.compile else None)


def _sb3(algo: str, n_actions: int, seed: int) -> _Contender:
    """stable-baselines3's SAC or DQN with our encoder as features extractor, replay filled."""
    try:
        import gymnasium as gym
        from stable_baselines3 import DQN, SAC
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    except ImportError as error:
        raise _Unavailable(f"stable-baselines3 is not installed ({error.name}): "
                           "pip install stable-baselines3 --no-deps") from None

    class Encoder(BaseFeaturesExtractor):
        """Our object-centric encoder as an SB3 features extractor."""

        def __init__(self, observation_space: gym.Space) -> None:
            encoder = ObjectCentricEncoder(LAYOUT, HIDDEN)
            super().__init__(observation_space, encoder.out_dim)
            self.encoder = encoder

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.encoder(obs)

    discrete = algo == "dqn"
    obs_space = gym.spaces.Box(-np.inf, np.inf, (LAYOUT.flat_dim,), np.float32)
    act_space = (gym.spaces.Discrete(n_actions) if discrete
                 else gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32))

    class SpacesOnly(gym.Env):
        """An environment that only declares the spaces; SB3 needs one to build the model."""

        observation_space = obs_space
        action_space = act_space

        def reset(self, *, seed: int | None = None, options: dict | None = None
                  ) -> tuple[np.ndarray, dict]:
            return np.zeros(LAYOUT.flat_dim, np.float32), {}

        def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
            return np.zeros(LAYOUT.flat_dim, np.float32), 0.0, False, False, {}

    common: dict[str, Any] = dict(
        learning_rate=3e-4, buffer_size=_REPLAY_SIZE, batch_size=BATCH, gamma=0.99, tau=0.005,
        learning_starts=0, device="cpu", seed=seed,
        policy_kwargs=dict(features_extractor_class=Encoder, net_arch=[HIDDEN, HIDDEN]))
    model: DQN | SAC
    if discrete:
        # ours copies its target every 2000 updates (DQNConfig.target_period): the same here
        model = DQN("MlpPolicy", SpacesOnly(), **{**common, "tau": 1.0},
                    target_update_interval=DQNConfig().target_period)
    else:
        common["policy_kwargs"]["share_features_extractor"] = False
        model = SAC("MlpPolicy", SpacesOnly(), ent_coef="auto_0.1", **common)
    model.set_logger(Logger(folder=None, output_formats=[]))
    data = _random_transitions(1 if discrete else ACT_DIM, n_actions, seed)
    buffer, n = model.replay_buffer, _REPLAY_SIZE
    assert buffer is not None and buffer.buffer_size == n
    buffer.observations[:, 0] = data["obs"]
    buffer.next_observations[:, 0] = data["next_obs"]
    buffer.actions[:, 0] = data["action"]
    buffer.rewards[:, 0] = data["reward"]
    buffer.dones[:, 0] = data["terminated"]
    buffer.pos, buffer.full = 0, True

    def updates(k: int) -> None:
        model.train(gradient_steps=k, batch_size=BATCH)

    return _Contender(updates)


_RATIOS = (("sac_compiled_over_sb3", "sac_compiled", "sb3_sac"),
           ("sac_eager_over_sb3", "sac_eager", "sb3_sac"),
           ("sac_compiled_over_eager", "sac_compiled", "sac_eager"),
           ("dqn_compiled_over_sb3", "dqn_compiled", "sb3_dqn"),
           ("dqn_eager_over_sb3", "dqn_eager", "sb3_dqn"),
           ("dqn_compiled_over_eager", "dqn_compiled", "dqn_eager"))


def _ratios(rows: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Best-round wall-clock ratios of ours over SB3 and of compiled over eager."""
    out = {}
    for key, ours, ref in _RATIOS:
        a, b = rows.get(ours, {}).get("updates_per_s"), rows.get(ref, {}).get("updates_per_s")
        if a and b:
            out[key] = a / b
    return out


def _print_table(results: dict[str, Any]) -> None:
    setup, machine = results["setup"], results["machine"]
    print(f"learner updates/s: batch {setup['batch']}, {setup['hidden']}-unit nets, "
          f"{machine['torch_threads']} torch thread, {machine['cpus']} CPUs, "
          f"load {machine['loadavg_1min']:.2f}, best of {setup['rounds']} rounds "
          f"x {setup['updates_per_round']} updates")
    print(f"{'contender':<14}{'upd/s':>9}{'median':>9}{'upd/cpu-s':>11}{'compile s':>11}")
    for name, row in results["rows"].items():
        if "note" in row:
            print(f"{name:<14}  {row['note']}")
            continue
        compile_s = (f"{row['compile_s']:.1f}" + ("" if row["compiled"] else " (fell back)")
                     if "compile_s" in row else "-")
        print(f"{name:<14}{row['updates_per_s']:>9.0f}{row['updates_per_s_median']:>9.0f}"
              f"{row['updates_per_cpu_s']:>11.0f}{compile_s:>11}")
    for name, ratio in results["ratios"].items():
        print(f"  {name:<34}{ratio:6.2f}x")
    target = results["target"]
    verdict = {True: "met", False: "NOT met", None: "not measured"}[target["met"]]
    print(f"target sac_compiled_over_sb3 >= {target['sac_compiled_over_sb3']:.1f}x: {verdict}")


if __name__ == "__main__":
    run(sys.argv[1:])
