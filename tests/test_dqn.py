"""Double DQN: picks the best skill, bootstraps through a two-step MDP, repeats and resumes."""

from __future__ import annotations

import dataclasses
import io
import math
import shutil

import numpy as np
import pytest
import torch

from slidebench.core import ObsLayout
from slidebench.learners.buffer import ReplayBuffer
from slidebench.learners.dqn import DQNConfig, DQNLearner, double_dqn_target, linear_epsilon

LAYOUT = ObsLayout(gripper_dim=3, n_slots=1, object_dim=2)
# Small nets and a faster target keep each learning test at a few seconds.
FAST = DQNConfig(hidden=32, batch_size=64, lr=1e-3, target_period=20)


def _obs(state: int) -> np.ndarray:
    """State i in {0, 1, 2} as a one-hot gripper feature, with one empty object slot."""
    return LAYOUT.flatten({"gripper": np.eye(3, dtype=np.float32)[state],
                           "objects": np.zeros((1, 2)), "object_mask": np.zeros(1)})


def _replay(transitions: list[tuple[int, int, float, int, bool]], copies: int) -> ReplayBuffer:
    """Every (state, action, reward, next_state, terminated) `copies` times; actions stored as a
    one-column float action, the way a high-level replay may hold skill indices."""
    replay = ReplayBuffer(len(transitions) * copies, LAYOUT.flat_dim, 1)
    for _ in range(copies):
        for s, a, r, s2, done in transitions:
            replay.add(_obs(s), np.array([a]), r, _obs(s2), terminated=done)
    return replay


def _train(learner: DQNLearner, replay: ReplayBuffer, updates: int) -> None:
    rng = np.random.default_rng(0)
    for _ in range(updates):
        learner.update(replay.sample(learner.cfg.batch_size, rng))


def test_dqn_picks_the_best_skill_per_context() -> None:
    rewards = np.array([[0.1, 0.9, 0.3, 0.0], [0.8, 0.2, 0.1, 0.4], [0.0, 0.1, 0.2, 1.0]])
    transitions = [(c, a, float(rewards[c, a]), c, True) for c in range(3) for a in range(4)]
    learner = DQNLearner(LAYOUT, n_actions=4, cfg=FAST, seed=0)
    _train(learner, _replay(transitions, copies=8), updates=400)
    rng = np.random.default_rng(0)
    for context in range(3):
        assert learner.act(_obs(context), epsilon=0.0, rng=rng) == rewards[context].argmax()
        np.testing.assert_allclose(learner.q_values(_obs(context)), rewards[context], atol=0.1)


def test_dqn_bootstraps_through_a_two_step_mdp() -> None:
    """In state 0, skill 0 pays 0.5 and ends; skill 1 pays nothing but leads to state 1, where
    skill 2 pays 1. With gamma 0.99 skill 1 is best in state 0 -- only through the target."""
    transitions = [(0, 0, 0.5, 0, True), (0, 1, 0.0, 1, False), (0, 2, 0.0, 0, True),
                   (1, 0, 0.0, 1, True), (1, 1, 0.0, 1, True), (1, 2, 1.0, 1, True)]
    learner = DQNLearner(LAYOUT, n_actions=3, cfg=FAST, seed=1)
    _train(learner, _replay(transitions, copies=10), updates=600)
    q0, q1 = learner.q_values(np.stack([_obs(0), _obs(1)]))
    assert q1.argmax() == 2 and q0.argmax() == 1
    assert q0[1] == pytest.approx(0.99 * q1[2], abs=0.1)


def test_double_dqn_target_evaluates_the_online_choice_with_the_target_net() -> None:
    online = torch.tensor([[1.0, 3.0, 2.0], [5.0, 0.0, 0.0]])
    target = torch.tensor([[9.0, 4.0, 7.0], [1.0, 2.0, 8.0]])
    y = double_dqn_target(torch.tensor([1.0, 0.5]), torch.tensor([1.0, 0.0]), online, target,
                          gamma=0.5)
    # Row 0: online picks action 1, the target values it 4 (not its own max, 9). Row 1 ends.
    torch.testing.assert_close(y, torch.tensor([1.0 + 0.5 * 4.0, 0.5]))


def test_double_dqn_target_is_clipped_to_the_bound() -> None:
    online = torch.tensor([[1.0, 3.0], [0.0, 2.0], [0.0, 0.0]])
    target = torch.tensor([[0.0, 40.0], [0.0, -40.0], [0.0, 0.0]])
    reward = torch.tensor([0.0, 0.0, 0.5])
    args = (reward, torch.ones(3), online, target, 0.5)
    torch.testing.assert_close(double_dqn_target(*args, bound=3.0), torch.tensor([3.0, -3.0, 0.5]))
    torch.testing.assert_close(double_dqn_target(*args), torch.tensor([20.0, -20.0, 0.5]))


def test_target_network_is_a_frozen_copy_between_periods() -> None:
    """The target that evaluates the online argmax stays fixed for `target_period` updates, then
    becomes the online network (a Polyak target would trail the online one by a few updates, and
    Double DQN's evaluation would carry the same noise as its choice)."""
    learner = DQNLearner(LAYOUT, 6, FAST, seed=3)
    start = learner.state_dict()["target_network"]
    for batch in _batches(FAST.target_period, n_actions=6):
        learner.update(batch)
        state = learner.state_dict()
        same = all(torch.equal(state["target_network"][k], start[k]) for k in start)
        copied = all(torch.equal(state["target_network"][k], state["q_network"][k]) for k in start)
        assert same if state["adam"]["step"] < FAST.target_period else copied and not same


def test_epsilon_schedule_and_exploration() -> None:
    assert linear_epsilon(0, 1.0, 0.05, 10_000) == 1.0
    assert linear_epsilon(5_000, 1.0, 0.05, 10_000) == pytest.approx(0.525)
    assert linear_epsilon(10_000, 1.0, 0.05, 10_000) == linear_epsilon(50_000, 1.0, 0.05, 10_000)
    assert linear_epsilon(50_000, 1.0, 0.05, 10_000) == pytest.approx(0.05)
    learner = DQNLearner(LAYOUT, n_actions=5, cfg=DQNConfig(epsilon_decay=0.1), seed=0,
                         stage_steps=1000)
    rng = np.random.default_rng(0)
    greedy = int(np.argmax(learner.q_values(_obs(0))))
    assert {learner.act(_obs(0), 0.0, rng) for _ in range(20)} == {greedy}
    assert {learner.act(_obs(0), 1.0, rng) for _ in range(200)} == set(range(5))
    assert learner.act_steps == 0  # explicit epsilons leave the schedule alone
    for _ in range(100):
        learner.act(_obs(0), None, rng)
    assert learner.act_steps == 100 and learner.epsilon == pytest.approx(0.05)


def _batches(n: int, n_actions: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    rng = np.random.default_rng(seed)
    size = 256
    replay = ReplayBuffer(size, LAYOUT.flat_dim, 1)
    replay.add_batch(rng.standard_normal((size, LAYOUT.flat_dim)),
                     rng.integers(n_actions, size=(size, 1)), rng.standard_normal(size),
                     rng.standard_normal((size, LAYOUT.flat_dim)), rng.random(size) < 0.2)
    return [replay.sample(FAST.batch_size, rng) for _ in range(n)]


def _assert_same_state(a: dict, b: dict) -> None:
    for key in ("q_network", "target_network"):
        for name in a[key]:
            assert torch.equal(a[key][name], b[key][name]), (key, name)
    assert torch.equal(a["adam"]["exp_avg"], b["adam"]["exp_avg"])
    assert (a["adam"]["step"], a["act_steps"]) == (b["adam"]["step"], b["act_steps"])


def test_equal_seeds_give_identical_updates() -> None:
    batches = _batches(4, n_actions=6)
    a, b = (DQNLearner(LAYOUT, 6, FAST, seed=2) for _ in range(2))
    for batch in batches:
        assert a.update(batch) == b.update(batch)
    _assert_same_state(a.state_dict(), b.state_dict())
    with pytest.raises(ValueError, match="skill indices"):
        a.update({**batches[0], "action": batches[0]["action"] + 6})


def test_state_dict_round_trip_resumes_bit_identically() -> None:
    batches = _batches(6, n_actions=6)
    uninterrupted, first = DQNLearner(LAYOUT, 6, FAST, seed=4), DQNLearner(LAYOUT, 6, FAST, seed=4)
    rng = np.random.default_rng(0)
    for batch in batches[:3]:
        uninterrupted.update(batch)
        first.update(batch)
        uninterrupted.act(_obs(0), None, rng)
        first.act(_obs(0), None, rng)
    saved = io.BytesIO()
    torch.save(first.state_dict(), saved)
    saved.seek(0)
    resumed = DQNLearner(LAYOUT, 6, FAST, seed=77)
    resumed.load_state_dict(torch.load(saved, weights_only=False))
    for batch in batches[3:]:
        assert uninterrupted.update(batch) == resumed.update(batch)
    _assert_same_state(uninterrupted.state_dict(), resumed.state_dict())
    assert uninterrupted.epsilon == resumed.epsilon


@pytest.mark.skipif(shutil.which("g++") is None and shutil.which("c++") is None,
                    reason="torch.compile's C++ backend needs a C++ compiler")
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_compiled_update_and_q_values_match_eager() -> None:
    batch = _batches(1, n_actions=6)[0]
    eager = DQNLearner(LAYOUT, 6, FAST, seed=6)
    compiled = DQNLearner(LAYOUT, 6, dataclasses.replace(FAST, compile=True), seed=6)
    metrics_c = compiled.update(batch)
    if not compiled.compiled:
        pytest.skip("torch.compile is unavailable here (the learner fell back to eager)")
    metrics_e = eager.update(batch)
    assert metrics_c == pytest.approx(metrics_e, rel=1e-5, abs=1e-6)
    a, b = compiled.state_dict(), eager.state_dict()
    for name in a["q_network"]:
        torch.testing.assert_close(a["q_network"][name], b["q_network"][name], rtol=0, atol=1e-6)
    obs = batch["next_obs"][:1].numpy()
    np.testing.assert_allclose(compiled.q_values(obs), eager.q_values(obs), rtol=0, atol=1e-5)
    assert compiled.compiled


def _noise_replay(size: int, k: int, seed: int) -> tuple[ObsLayout, ReplayBuffer]:
    """A smooth random walk of states, random skills, and rewards that are zero-mean noise: the
    true value of every policy is 0, so any Q far from it is the max's bias compounding."""
    layout = ObsLayout(gripper_dim=3, n_slots=3, object_dim=8)
    rng = np.random.default_rng(seed)
    walk = np.tanh(np.cumsum(0.1 * rng.standard_normal((size + 1, layout.flat_dim)), axis=0))
    replay = ReplayBuffer(size, layout.flat_dim, 1)
    replay.add_batch(walk[:-1], rng.integers(k, size=(size, 1)), 0.3 * rng.standard_normal(size),
                     walk[1:], np.zeros(size, bool))
    return layout, replay


@pytest.mark.slow
@pytest.mark.parametrize(("period", "bound", "limit"), [
    (DQNConfig().target_period, math.inf, 0.5), (50, math.inf, None), (50, 2.0, 2.5)])
def test_q_of_pure_noise_rewards_stays_near_zero(period: int, bound: float,
                                                 limit: float | None) -> None:
    """64 skills, every transition replayed ~40 times (SLIDE's high-level replay ratio is ~128):
    with the default periodic target, mean Q stays within 0.5 of the true 0 once the target has
    been copied; with a target that trails the online network by a few dozen updates (as a Polyak
    average does), the same data diverge (a period of 200 still climbs past 2.5 in 3k updates),
    unless the TD targets are clipped to what the task can pay, which holds Q near that bound."""
    layout, replay = _noise_replay(10_000, 64, seed=0)
    learner = DQNLearner(layout, 64, dataclasses.replace(DQNConfig(), target_period=period), 0,
                         value_bound=bound)
    rng = np.random.default_rng(1)
    q = [learner.update(replay.sample(128, rng))["q_mean"] for _ in range(3_000)]
    late = np.abs(np.asarray(q[2_500:]))
    assert (late.max() < limit) if limit is not None else (late.max() > 10.0)


def test_clip_target_off_leaves_the_targets_unbounded() -> None:
    """`DQNConfig.clip_target=False` ignores the bound: the learner's targets are the plain ones."""
    on = DQNLearner(LAYOUT, 3, FAST, seed=0, value_bound=1.0)
    off = DQNLearner(LAYOUT, 3, dataclasses.replace(FAST, clip_target=False), seed=0,
                     value_bound=1.0)
    assert on.target_bound == 1.0 and off.target_bound == math.inf
