"""The one environment <-> method loop: pre-training, target stage, evaluation, checkpoints.

Iterations are environment steps (the paper's "500K iterations" of pre-training and "800k
iterations" in the target task). Evaluation runs `eval_episodes` episodes with `explore=False` on a
separate copy of the target environment every `eval_every` target iterations; each round's initial
states are drawn from a stream seeded by (run seed, round iteration), so a round's return depends
on what was learned by then and never on how many rounds came before. Checkpoints
are taken at episode boundaries and hold every RNG state, so a resumed run repeats the
uninterrupted one exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import dm_env
import numpy as np

from slidebench.core import EnvInfo, Episode, EpisodeContext, ObsLayout, ParamsChoice, Phase, Transition
from slidebench.envs.registry import family_of, make_env
from slidebench.envs.tabletop import EPISODE_STEPS, TabletopEnvironment
from slidebench.methods.protocol import Method


@dataclass(frozen=True)
class Budget:
    """How long each stage runs and how often it is evaluated and checkpointed (iterations)."""

    pretrain_iters: int
    target_iters: int
    eval_every: int
    eval_episodes: int
    checkpoint_every: int


def env_info(env: TabletopEnvironment, target_iters: int = 0) -> EnvInfo:
    """The static facts a method is built from (shapes, action bounds, the task space, the target
    stage's length, the most the target task can pay)."""
    timestep = env.reset()
    spec = env.action_spec()
    return EnvInfo(family=env.task.family, layout=ObsLayout.from_observation(timestep.observation),
                   act_dim=int(spec.shape[0]), action_low=np.asarray(spec.minimum),
                   action_high=np.asarray(spec.maximum), space=env.task.space,
                   horizon=EPISODE_STEPS, target_iters=target_iters,
                   return_bound=env.task.return_bound())


class _ParamsSlot:
    """The `params` callable of the pre-training env: it forwards to the method's latest choice."""

    def __init__(self) -> None:
        self.choice: ParamsChoice = None

    def __call__(self, rng: np.random.Generator) -> Mapping[str, Any]:
        if self.choice is None:
            return self.space_sample(rng)
        if callable(self.choice):
            return self.choice(rng)
        return self.choice

    space_sample: Callable[[np.random.Generator], Mapping[str, Any]]


class EpisodeObserver(Protocol):
    """Sees every episode the loop runs (training and evaluation), e.g. to record it."""

    def on_episode_start(self, env: TabletopEnvironment, context: EpisodeContext,
                         timestep: dm_env.TimeStep) -> None: ...

    def on_step(self, env: TabletopEnvironment, action: np.ndarray, skill: int | None,
                timestep: dm_env.TimeStep) -> None: ...

    def on_episode_end(self, env: TabletopEnvironment) -> None: ...


def run_episode(env: TabletopEnvironment, method: Method, layout: ObsLayout,
                context: EpisodeContext, learn: bool,
                observers: Sequence[EpisodeObserver] = ()) -> tuple[Episode, dict[str, float]]:
    """One episode; with `learn`, every transition and the episode go to the method."""
    phase, explore = context.phase, not context.evaluation
    timestep = env.reset()
    for observer in observers:
        observer.on_episode_start(env, context, timestep)
    obs = [layout.flatten(timestep.observation)]
    actions: list[np.ndarray] = []
    rewards: list[float] = []
    metrics: dict[str, float] = {}
    while not timestep.last():
        action = method.act(obs[-1], phase, explore)
        timestep = env.step(action)
        for observer in observers:
            observer.on_step(env, action, method.current_skill(), timestep)
        obs.append(layout.flatten(timestep.observation))
        actions.append(np.asarray(action, np.float32))
        rewards.append(float(timestep.reward))
        if learn:
            ended = timestep.discount == 0.0
            metrics = method.observe(Transition(obs[-2], actions[-1], rewards[-1], obs[-1],
                                                terminated=ended,
                                                truncated=timestep.last() and not ended),
                                     phase) or metrics
    episode = Episode(np.stack(obs), np.stack(actions), np.asarray(rewards, np.float32),
                      dict(env.task.params), terminated=bool(timestep.discount == 0.0))
    for observer in observers:
        observer.on_episode_end(env)
    if learn:
        metrics = {**metrics, **method.end_episode(episode, phase)}
    return episode, metrics


@dataclass
class LoopState:
    """Counters of a run; with the RNG states, all the loop itself needs to resume."""

    phase: Phase = "pretrain"
    iteration: int = 0           # within the current phase
    episodes: int = 0            # training episodes within the current phase
    next_eval: int = 0


class LoopLogger:
    """Where a loop reports: each evaluation round, each training episode's metrics and each
    moment to checkpoint. This base drops them (tests, benchmarks); a run writes them to its
    directory (`slidebench.run.RunLogger`)."""

    def evaluated(self, iteration: int, returns: list[float]) -> None:
        """An evaluation round of the target stage at `iteration`: its episodes' returns."""

    def trained(self, phase: Phase, iteration: int, metrics: dict[str, float]) -> None:
        """A training episode ended at `iteration` of `phase`, with the method's metrics."""

    def checkpoint(self, loop: Loop) -> None:
        """Save what resuming needs (`loop.state_dict()`): every `checkpoint_every` iterations,
        at the stage boundary and at the end."""


class Loop:
    """Drives one run of a method on one target task (pre-training on its family first)."""

    def __init__(self, method_factory: Callable[[EnvInfo], Method], task: str, seed: int,
                 budget: Budget, logger: LoopLogger | None = None,
                 observers: Sequence[EpisodeObserver] = ()) -> None:
        self.task, self.budget = task, budget
        family = family_of(task)
        seeds = np.random.SeedSequence(seed).generate_state(4)
        self._slot = _ParamsSlot()
        self.pretrain_env = make_env(family, seed=int(seeds[0]), params=self._slot)
        self._slot.space_sample = self.pretrain_env.task.space.sample
        self.target_env = make_env(task, seed=int(seeds[1]))
        self.eval_env = make_env(task, seed=int(seeds[2]))
        self._eval_seed = int(seeds[2])
        self.rng = np.random.default_rng(int(seeds[3]))
        info = env_info(self.target_env, budget.target_iters)
        self.layout = info.layout
        self.method = method = method_factory(info)
        self.state = LoopState(phase="pretrain" if method.pretrains and budget.pretrain_iters
                               else "target")
        self.logger = logger or LoopLogger()
        self.observers = tuple(observers)
        self._since_checkpoint = 0

    def evaluate(self) -> list[float]:
        """Returns of `eval_episodes` greedy episodes on the target task."""
        # The nominal iteration of this round (the one eval.csv logs), not the episode boundary
        # where it happened to run.
        context = EpisodeContext("target", self.state.next_eval, evaluation=True,
                                 index=self.state.next_eval // self.budget.eval_every)
        self.eval_env.task.reseed(int(np.random.SeedSequence(
            [self._eval_seed, self.state.next_eval]).generate_state(1)[0]))
        return [float(run_episode(self.eval_env, self.method, self.layout, context, learn=False,
                                  observers=self.observers)[0].rewards.sum())
                for _ in range(self.budget.eval_episodes)]

    def run(self, progress: Callable[[int, dict[str, float]], None] | None = None) -> None:
        """Run (or continue) until both stages are done."""
        b, s = self.budget, self.state
        while True:
            if s.phase == "pretrain" and s.iteration >= b.pretrain_iters:
                s.phase, s.iteration, s.next_eval, s.episodes = "target", 0, 0, 0
                self._since_checkpoint = 0
                self.logger.checkpoint(self)
            if s.phase == "target" and s.next_eval <= s.iteration and s.next_eval <= b.target_iters:
                self.logger.evaluated(s.next_eval, self.evaluate())
                s.next_eval += b.eval_every
            if s.phase == "target" and s.iteration >= b.target_iters:
                return
            env = self.pretrain_env if s.phase == "pretrain" else self.target_env
            choice = self.method.begin_episode(s.phase, self.rng)
            if s.phase == "pretrain":
                self._slot.choice = choice
            context = EpisodeContext(s.phase, s.iteration, evaluation=False, index=s.episodes)
            episode, metrics = run_episode(env, self.method, self.layout, context, learn=True,
                                           observers=self.observers)
            steps = len(episode.actions)
            s.iteration += steps
            s.episodes += 1
            self._since_checkpoint += steps
            metrics = {"return": float(episode.rewards.sum()), **metrics}
            self.logger.trained(s.phase, s.iteration, metrics)
            if progress is not None:
                progress(steps, metrics)
            if self._since_checkpoint >= b.checkpoint_every:
                self._since_checkpoint = 0
                self.logger.checkpoint(self)

    def state_dict(self) -> dict[str, Any]:
        """What resuming needs: the method's state, every random stream the loop owns (the envs'
        task streams and its own) and its counters."""
        return {"method": self.method.state_dict(),
                "streams": {"loop": self.rng.bit_generator.state,
                            "envs": [e.task.rng.bit_generator.state
                                     for e in (self.pretrain_env, self.target_env, self.eval_env)]},
                "counters": {**vars(self.state), "since_checkpoint": self._since_checkpoint}}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.method.load_state_dict(state["method"])
        streams, counters = state["streams"], dict(state["counters"])
        self.rng.bit_generator.state = streams["loop"]
        for env, env_state in zip((self.pretrain_env, self.target_env, self.eval_env),
                                  streams["envs"], strict=True):
            env.task.rng.bit_generator.state = env_state
        self._since_checkpoint = counters.pop("since_checkpoint")
        self.state = LoopState(**counters)
