"""SAC: learns reaches (plain and skill-conditioned), repeats exactly, resumes exactly, compiles."""

from __future__ import annotations

import copy
import io
import os
import shutil
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch

from slidebench.core import ObsLayout
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.flat import adam_scalars, adam_step
from slidebench.learners.sac import SACConfig, SACLearner, squashed_gaussian

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ObsLayout(gripper_dim=3, n_slots=1, object_dim=2)
GOALS = np.array([[0.5, -0.5, 0.3], [-0.5, 0.5, -0.3]], np.float32)
HORIZON = 15
# Small nets, small batches and a higher learning rate keep the learning tests at ~10 s each.
FAST = SACConfig(hidden=32, batch_size=64, lr=1e-3)


class PointReach:
    """A point gripper in [-1, 1]^3 moved 0.15 per unit action; reward -distance to the goal of
    the current skill (the observation does not show the goal: the skill index must)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.pos = np.zeros(3, np.float32)
        self.goal = GOALS[0]
        self.t = 0

    def reset(self, skill: int = 0) -> np.ndarray:
        self.goal = GOALS[skill]
        self.pos = self.rng.uniform(-0.3, 0.3, 3).astype(np.float32)
        self.t = 0
        return self.obs()

    def obs(self) -> np.ndarray:
        return LAYOUT.flatten({"gripper": self.pos, "objects": np.zeros((1, 2)),
                               "object_mask": np.zeros(1)})

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        self.pos = np.clip(self.pos + 0.15 * np.clip(action, -1, 1), -1, 1).astype(np.float32)
        self.t += 1
        return self.obs(), -float(np.linalg.norm(self.pos - self.goal)), self.t >= HORIZON


def _train(learner: SACLearner, env_steps: int, seed: int = 0, random_steps: int = 300) -> None:
    """Uniform random actions first, then the stochastic policy with one update per step."""
    k = learner.n_skills
    rng = np.random.default_rng(seed)
    env = PointReach(rng)
    replay = ReplayBuffer(env_steps, LAYOUT.flat_dim, 3, {"skill": 1} if k else {})
    skill = 0
    obs = env.reset(skill)
    for step in range(env_steps):
        if step < random_steps:
            action = rng.uniform(-1, 1, 3)
        else:
            action = learner.act(obs, skill if k else None, deterministic=False)
        next_obs, reward, truncated = env.step(action)
        # Time-limit truncation is not termination: the transition keeps bootstrapping.
        replay.add(obs, action, reward, next_obs, terminated=False,
                   **({"skill": skill} if k else {}))
        obs = next_obs
        if truncated:
            skill = int(rng.integers(k)) if k else 0
            obs = env.reset(skill)
        if step >= random_steps:
            learner.update(replay.sample(learner.cfg.batch_size, rng))


def _evaluate(policy: Callable[[np.ndarray], np.ndarray], skill: int, episodes: int = 10
              ) -> tuple[float, float]:
    """Mean return and mean final distance to the skill's goal, from fixed start states."""
    env = PointReach(np.random.default_rng(123))
    returns, distances = [], []
    for _ in range(episodes):
        obs, total, done = env.reset(skill), 0.0, False
        while not done:
            obs, reward, done = env.step(policy(obs))
            total += reward
        returns.append(total)
        distances.append(float(np.linalg.norm(env.pos - env.goal)))
    return float(np.mean(returns)), float(np.mean(distances))


def _random_return(skill: int) -> float:
    rng = np.random.default_rng(7)
    return _evaluate(lambda _: rng.uniform(-1, 1, 3), skill)[0]


@pytest.mark.slow
def test_sac_learns_a_reach() -> None:
    learner = SACLearner(LAYOUT, act_dim=3, n_skills=0, cfg=FAST, seed=0)
    _train(learner, env_steps=1500)
    learned, distance = _evaluate(lambda o: learner.act(o, None, deterministic=True), 0)
    random = _random_return(0)  # about -13; reaching the goal quickly gives about -3
    assert learned > 0.5 * random, (learned, random)
    assert distance < 0.25


@pytest.mark.slow
def test_skill_conditioned_sac_learns_two_reaches() -> None:
    learner = SACLearner(LAYOUT, act_dim=3, n_skills=2, cfg=FAST, seed=0)
    _train(learner, env_steps=2000)
    for skill in (0, 1):
        learned, distance = _evaluate(partial(learner.act, skill=skill, deterministic=True),
                                      skill)
        other_goal = GOALS[1 - skill]
        final = _final_position(learner, skill)
        assert learned > 0.5 * _random_return(skill), (skill, learned)
        assert distance < 0.3, (skill, distance)
        assert np.linalg.norm(final - GOALS[skill]) < np.linalg.norm(final - other_goal)


def _final_position(learner: SACLearner, skill: int) -> np.ndarray:
    env = PointReach(np.random.default_rng(5))
    obs, done = env.reset(skill), False
    while not done:
        obs, _, done = env.step(learner.act(obs, skill, deterministic=True))
    return env.pos


def _batches(n: int, k: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """n random replay batches of the test layout (with a skill column when k > 0)."""
    rng = np.random.default_rng(seed)
    replay = ReplayBuffer(256, LAYOUT.flat_dim, 3, {"skill": 1} if k else {})
    size = 256
    replay.add_batch(rng.standard_normal((size, LAYOUT.flat_dim)), rng.uniform(-1, 1, (size, 3)),
                     rng.standard_normal(size), rng.standard_normal((size, LAYOUT.flat_dim)),
                     rng.random(size) < 0.1, **({"skill": rng.integers(k, size=size)} if k else {}))
    return [replay.sample(FAST.batch_size, rng) for _ in range(n)]


def _assert_same_state(a: dict, b: dict) -> None:
    for key in ("actor", "critics", "critic_targets"):
        for name in a[key]:
            assert torch.equal(a[key][name], b[key][name]), (key, name)
    assert torch.equal(a["log_alpha"], b["log_alpha"])
    assert torch.equal(a["adam"]["exp_avg_sq"], b["adam"]["exp_avg_sq"])
    assert a["adam"]["step"] == b["adam"]["step"]


def test_equal_seeds_give_identical_updates_and_actions() -> None:
    batches = _batches(4, k=3)
    a, b = (SACLearner(LAYOUT, 3, 3, FAST, seed=11) for _ in range(2))
    for batch in batches:
        assert a.update(batch) == b.update(batch)
    _assert_same_state(a.state_dict(), b.state_dict())
    obs = batches[0]["obs"][0].numpy()
    np.testing.assert_array_equal(a.act(obs, 1, deterministic=False),
                                  b.act(obs, 1, deterministic=False))
    other = SACLearner(LAYOUT, 3, 3, FAST, seed=12)
    assert not torch.equal(other.state_dict()["actor"]["head.0.weight"],
                           a.state_dict()["actor"]["head.0.weight"])


def test_state_dict_round_trip_resumes_bit_identically() -> None:
    batches = _batches(6, k=2)
    uninterrupted = SACLearner(LAYOUT, 3, 2, FAST, seed=3)
    first = SACLearner(LAYOUT, 3, 2, FAST, seed=3)
    for batch in batches[:3]:
        uninterrupted.update(batch)
        first.update(batch)
    obs = batches[0]["obs"][:4].numpy()
    uninterrupted.act_batch(obs, [0, 1, 0, 1], deterministic=False)
    first.act_batch(obs, [0, 1, 0, 1], deterministic=False)
    saved = io.BytesIO()
    torch.save(first.state_dict(), saved)
    saved.seek(0)
    resumed = SACLearner(LAYOUT, 3, 2, FAST, seed=999)  # different seed: everything is restored
    resumed.load_state_dict(torch.load(saved, weights_only=False))
    for batch in batches[3:]:
        assert uninterrupted.update(batch) == resumed.update(batch)
    _assert_same_state(uninterrupted.state_dict(), resumed.state_dict())
    np.testing.assert_array_equal(uninterrupted.act_batch(obs, [1, 1, 0, 0], False),
                                  resumed.act_batch(obs, [1, 1, 0, 0], False))


def test_adam_step_matches_torch_optim_adam() -> None:
    gen = torch.Generator().manual_seed(0)
    theta = torch.randn(50, generator=gen)
    param = torch.nn.Parameter(theta.clone())
    optim = torch.optim.Adam([param], lr=3e-4, betas=(0.9, 0.999), eps=1e-8)
    m, v = torch.zeros(50), torch.zeros(50)
    for step in range(1, 6):
        grad = torch.randn(50, generator=gen)
        param.grad = grad.clone()
        optim.step()
        theta, m, v = adam_step(theta, grad, m, v, adam_scalars(step, 3e-4, (0.9, 0.999)),
                                (0.9, 0.999), 1e-8)
    torch.testing.assert_close(theta, param.detach(), rtol=0, atol=1e-7)


def test_squashed_gaussian_log_prob_matches_torch_distributions() -> None:
    gen = torch.Generator().manual_seed(0)
    mean, raw = torch.randn(64, 3, generator=gen), torch.randn(64, 3, generator=gen)
    noise = torch.randn(64, 3, generator=gen)
    action, log_prob = squashed_gaussian(mean, raw, noise, (-5.0, 2.0))
    log_std = -5.0 + 3.5 * (torch.tanh(raw) + 1)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mean, log_std.exp()),
        torch.distributions.TanhTransform(cache_size=1))
    u = mean + log_std.exp() * noise
    expected = dist.log_prob(dist.transforms[0](u)).sum(-1)  # cached: exact inverse
    assert action.abs().max() <= 1.0
    torch.testing.assert_close(log_prob, expected, rtol=1e-4, atol=1e-4)


def test_skill_arguments_are_checked() -> None:
    obs = np.zeros(LAYOUT.flat_dim, np.float32)
    plain = SACLearner(LAYOUT, 3, 0, FAST, seed=0)
    skilled = SACLearner(LAYOUT, 3, 2, FAST, seed=0)
    action = plain.act(obs, None, deterministic=False)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)
    with pytest.raises(ValueError):
        plain.act(obs, 0, deterministic=True)
    with pytest.raises(ValueError):
        skilled.act(obs, None, deterministic=True)
    with pytest.raises(ValueError):
        skilled.act(obs, 2, deterministic=True)
    first, second = (skilled.act(obs, 1, False, np.random.default_rng(4)) for _ in range(2))
    np.testing.assert_array_equal(first, second)  # the noise comes from the given generator
    batch = _batches(1, k=2)[0]
    with pytest.raises(ValueError, match="skill indices"):
        skilled.update({**batch, "skill": batch["skill"] + 2})


@pytest.mark.skipif(shutil.which("g++") is None and shutil.which("c++") is None,
                    reason="torch.compile's C++ backend needs a C++ compiler")
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_compiled_update_and_acting_match_eager() -> None:
    """One compiled update (~30 s to compile cold, ~5 s from .cache/inductor) equals eager, and
    so do the compiled policy's actions after it (stochastic and deterministic)."""
    layout = ObsLayout(gripper_dim=3, n_slots=3, object_dim=8)  # the PushEnv layout
    cfg = SACConfig(hidden=64, batch_size=128)
    eager = SACLearner(layout, 3, 2, cfg, seed=5)
    compiled = SACLearner(layout, 3, 2, SACConfig(hidden=64, batch_size=128, compile=True), seed=5)
    rng = np.random.default_rng(0)
    batch = {"obs": torch.randn(128, layout.flat_dim), "action": torch.rand(128, 3) * 2 - 1,
             "reward": torch.randn(128), "next_obs": torch.randn(128, layout.flat_dim),
             "discount": torch.ones(128), "skill": torch.from_numpy(rng.integers(2, size=128))}
    metrics_c = compiled.update(copy.deepcopy(batch))
    if not compiled.compiled:
        pytest.skip("torch.compile is unavailable here (the learner fell back to eager)")
    metrics_e = eager.update(batch)
    for key in metrics_e:
        assert metrics_c[key] == pytest.approx(metrics_e[key], rel=1e-5, abs=1e-6)
    a, b = compiled.state_dict(), eager.state_dict()
    for key in ("actor", "critics", "critic_targets"):
        for name in a[key]:
            torch.testing.assert_close(a[key][name], b[key][name], rtol=0, atol=1e-6)
    torch.testing.assert_close(a["log_alpha"], b["log_alpha"], rtol=0, atol=1e-6)
    obs = rng.standard_normal((1, layout.flat_dim)).astype(np.float32)
    for deterministic in (False, True):
        np.testing.assert_allclose(compiled.act_batch(obs, [1], deterministic),
                                   eager.act_batch(obs, [1], deterministic), rtol=0, atol=1e-6)
    assert compiled.compiled


def test_compiled_graphs_go_to_the_checkout_cache_unless_the_user_chose_one(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Importing torch._dynamo writes torch's default (the system tmp) into the variable; that
    value must not keep the kernels out of the checkout's .cache/inductor."""
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir

    from slidebench.learners import flat

    assert flat._INDUCTOR_CACHE.parents[1] / "pyproject.toml" == ROOT / "pyproject.toml"
    for preset in (None, default_cache_dir()):
        if preset is None:
            monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR", raising=False)
        else:
            monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", preset)
        flat.CompiledOrEager(lambda x: x, compile=True)
        assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == str(flat._INDUCTOR_CACHE)
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", "/somewhere/of/my/own")
    flat.CompiledOrEager(lambda x: x, compile=True)
    assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == "/somewhere/of/my/own"


def test_a_failed_compile_runs_eagerly_and_is_recorded(monkeypatch: pytest.MonkeyPatch) -> None:
    """No C++ compiler, an unsupported op: the learner keeps working eagerly, warns, and the run
    can record it (eager and compiled runs differ in float rounding)."""
    from slidebench.learners import flat

    def broken(fn, **_kw):
        def call(*_args):
            raise RuntimeError("no C++ compiler here")
        return call

    monkeypatch.setattr(torch, "compile", broken)
    before = len(flat.compile_fallbacks())
    add_one = flat.CompiledOrEager(lambda x: x + 1, compile=True)
    with pytest.warns(RuntimeWarning, match="no C\\+\\+ compiler here"):
        assert float(add_one(torch.ones(1))) == 2.0
    assert not add_one.compiled and float(add_one(torch.ones(1))) == 2.0
    new = flat.compile_fallbacks()[before:]
    assert len(new) == 1 and "no C++ compiler here" in new[0]


def test_action_bounds_map_the_policy_range_onto_the_envs() -> None:
    """TidyEnv's finger command lies in [0, 1]: a learner given those bounds acts within them and
    learns from them exactly as a [-1, 1] learner does from the mapped actions."""
    layout = ObsLayout(gripper_dim=4, n_slots=3, object_dim=8)   # the TidyEnv layout
    low, high = np.array([-1, -1, -1, 0], np.float32), np.ones(4, np.float32)
    cfg = SACConfig(hidden=32, batch_size=32)
    bounded = SACLearner(layout, 4, 2, cfg, seed=3, action_bounds=(low, high))
    plain = SACLearner(layout, 4, 2, cfg, seed=3)
    untouched = SACLearner(layout, 4, 2, cfg, seed=3, action_bounds=(-np.ones(4), np.ones(4)))
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((5, layout.flat_dim)).astype(np.float32)
    a_plain = plain.act_batch(obs, [0, 1, 0, 1, 0], deterministic=False, rng=np.random.default_rng(1))
    a_bounded = bounded.act_batch(obs, [0, 1, 0, 1, 0], deterministic=False, rng=np.random.default_rng(1))
    np.testing.assert_allclose(a_bounded, low + (a_plain + 1) / 2 * (high - low), atol=1e-6)
    assert (a_bounded[:, 3] >= 0).all() and (a_bounded <= 1).all()
    policy_actions = torch.rand(32, 4) * 2 - 1
    batch = {"obs": torch.randn(32, layout.flat_dim), "reward": torch.randn(32),
             "next_obs": torch.randn(32, layout.flat_dim), "discount": torch.ones(32),
             "skill": torch.from_numpy(rng.integers(2, size=32))}
    plain.update({**batch, "action": policy_actions})
    untouched.update({**batch, "action": policy_actions})
    env_actions = torch.as_tensor(low) + (policy_actions + 1) / 2 * torch.as_tensor(high - low)
    bounded.update({**batch, "action": env_actions})
    for key in ("actor", "critics"):
        for name, value in plain.state_dict()[key].items():
            torch.testing.assert_close(bounded.state_dict()[key][name], value, rtol=0, atol=1e-6)
            assert torch.equal(untouched.state_dict()[key][name], value)   # [-1, 1]: bit for bit


class PointAboveFloor(PointReach):
    """PointReach without a reward: falling below z = -0.45 ends the episode (a table collision)."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        obs, _, truncated = super().step(action)
        return obs, 0.0, truncated or bool(self.pos[2] < -0.45)


def _episode_length_after_training(cfg: SACConfig, env_steps: int = 2500, seed: int = 0) -> float:
    """Mean length of the stochastic policy's last 20 training episodes in PointAboveFloor."""
    rng = np.random.default_rng(seed)
    env, learner = PointAboveFloor(rng), SACLearner(LAYOUT, 3, 0, cfg, seed=seed)
    replay = ReplayBuffer(env_steps, LAYOUT.flat_dim, 3)
    obs, lengths = env.reset(), []
    for step in range(env_steps):
        action = learner.act(obs, None, deterministic=False) if step >= 300 else rng.uniform(-1, 1, 3)
        next_obs, _, done = env.step(action)
        collided = done and env.t < HORIZON
        replay.add(obs, action, 0.0, next_obs, terminated=collided)
        obs = next_obs
        if done:
            lengths.append(env.t)
            obs = env.reset()
        if step >= 300:
            learner.update(replay.sample(cfg.batch_size, rng))
    return float(np.mean(lengths[-20:]))


@pytest.mark.slow
def test_the_entropy_bonus_in_the_critic_pays_for_ending_episodes() -> None:
    """With no task reward, a negative soft reward (entropy at its target -|A|) makes a terminal
    collision the best action; kept out of the critic's target, ending early earns nothing.
    The log-std bound keeps the entropy negative from the first update, where a long run's
    entropy sits (-3.1 at the end of SLIDE's PushEnv pre-training)."""
    base = dict(hidden=32, batch_size=64, lr=1e-3, init_alpha=0.5, log_std_bounds=(-5.0, -2.0))
    with_bonus = _episode_length_after_training(SACConfig(**base, entropy_reward=True))
    without = _episode_length_after_training(SACConfig(**base, entropy_reward=False))
    assert with_bonus < 0.6 * HORIZON < without, (with_bonus, without)
