"""Behaviour of the task discriminator q(z|tau) and of the episode buffer that feeds it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from slidebench.core import ObsLayout
from slidebench.learners.discriminator import (
    DiscriminatorConfig,
    DiscriminatorLearner,
    discriminator_loss,
    skill_log_prob,
)
from slidebench.learners.trajectories import TrajectoryBuffer, discounted_return

torch.set_num_threads(1)

LAYOUT = ObsLayout(gripper_dim=4, n_slots=3, object_dim=5)
ACT_DIM = 3
HORIZON = 20


def _episodes(skills: np.ndarray, rng: np.random.Generator, differ: str
              ) -> dict[str, torch.Tensor]:
    """Synthetic trajectories of 5-20 steps in which the skill shows only in `differ`.

    "actions": actions around a skill-specific mean; "rewards": rewards around one; "initial": the
    initial gripper position only; "dynamics": the gripper drifts along a skill-specific direction,
    from a skill-independent start, so only the step-to-step change tells the skills apart.
    Everything else is skill-independent noise; steps past an episode's end are zero.
    """
    n = len(skills)
    direction = np.eye(LAYOUT.gripper_dim)[skills]                          # [n, G]
    steps = rng.integers(5, HORIZON + 1, size=n)
    mask = (np.arange(HORIZON)[None] < steps[:, None]).astype(np.float32)
    actions = rng.normal(0.0, 1.0, (n, HORIZON, ACT_DIM))
    rewards = rng.normal(0.0, 1.0, (n, HORIZON))
    gripper = rng.normal(0.0, 1.0, (n, HORIZON + 1, LAYOUT.gripper_dim))
    if differ == "actions":
        actions += 1.5 * direction[:, None, :ACT_DIM]
    elif differ == "rewards":
        rewards += 2.0 * (skills[:, None] - 1.0)
    elif differ == "initial":
        gripper[:, 0] += 4.0 * direction
    elif differ == "dynamics":
        drift = 0.5 * direction[:, None] + rng.normal(0.0, 0.3, gripper[:, 1:].shape)
        gripper[:, 1:] = gripper[:, :1] + np.cumsum(drift, axis=1)
    objects = rng.normal(0.0, 1.0, (n, HORIZON + 1, LAYOUT.n_slots * LAYOUT.object_dim))
    present = (rng.random((n, 1, LAYOUT.n_slots)) < 0.7).astype(float)
    present[:, :, 0] = 1.0
    obs = np.concatenate([gripper, objects, np.repeat(present, HORIZON + 1, axis=1)], axis=-1)
    obs *= np.concatenate([np.ones((n, 1)), mask], axis=1)[..., None]
    return {"obs": torch.tensor(obs, dtype=torch.float32),
            "actions": torch.tensor(actions * mask[..., None], dtype=torch.float32),
            "rewards": torch.tensor(rewards * mask, dtype=torch.float32),
            "step_mask": torch.tensor(mask)}


@pytest.mark.parametrize("differ", ["actions", "rewards", "initial", "dynamics"])
def test_learns_to_separate_skills_from_each_modality(differ: str) -> None:
    """Every modality of Fig. 4 reaches the classifier: > 90% held-out accuracy over 3 skills
    when the skills differ only in that modality, within 150 updates of batch 64."""
    n_skills = 3
    rng = np.random.default_rng(0)
    learner = DiscriminatorLearner(LAYOUT, ACT_DIM, n_skills, DiscriminatorConfig(lr=1e-3),
                                   seed=0)
    for _ in range(150):
        z = rng.integers(n_skills, size=64)
        learner.update(_episodes(z, rng, differ), torch.as_tensor(z))
    z = rng.integers(n_skills, size=512)
    traj = _episodes(z, rng, differ)
    log_prob = torch.stack([learner.log_prob(traj, torch.full((512,), k)) for k in range(3)], -1)
    accuracy = (log_prob.argmax(-1) == torch.as_tensor(z)).float().mean().item()
    assert accuracy > 0.9, accuracy


def test_log_prob_is_a_normalised_posterior() -> None:
    rng = np.random.default_rng(1)
    learner = DiscriminatorLearner(LAYOUT, ACT_DIM, 5, seed=0)
    traj = _episodes(rng.integers(4, size=16), rng, "actions")
    log_prob = torch.stack([learner.log_prob(traj, torch.full((16,), k)) for k in range(5)], -1)
    torch.testing.assert_close(log_prob.logsumexp(-1), torch.zeros(16), atol=1e-5, rtol=0)
    assert not log_prob.requires_grad


def test_score_is_the_verdict_of_the_weights_before_any_step() -> None:
    rng = np.random.default_rng(3)
    learner = DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=0)
    z = rng.integers(4, size=16)
    traj = _episodes(z, rng, "actions")
    log_q, correct = learner.score(traj, torch.as_tensor(z))
    logits = learner.net({k: torch.as_tensor(v).float() for k, v in traj.items()})
    torch.testing.assert_close(correct, logits.argmax(-1) == torch.as_tensor(z))
    metrics = learner.update(traj, torch.as_tensor(z))
    assert metrics["loss"] == pytest.approx(-log_q.mean().item(), rel=1e-5)
    assert metrics["accuracy"] == pytest.approx(correct.float().mean().item())
    assert not torch.allclose(learner.log_prob(traj, torch.as_tensor(z)), log_q)


def test_padding_beyond_the_last_step_is_ignored() -> None:
    rng = np.random.default_rng(2)
    learner = DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=0)
    traj = _episodes(rng.integers(4, size=8), rng, "actions")
    z = torch.arange(8) % 4
    before = learner.log_prob(traj, z)
    noisy = {k: v.clone() for k, v in traj.items()}
    invalid = traj["step_mask"] == 0
    noisy["actions"][invalid] = 100.0
    noisy["rewards"][invalid] = -100.0
    valid_obs = torch.cat([torch.ones(8, 1), traj["step_mask"]], dim=1)
    noisy["obs"][valid_obs == 0] = 7.0
    torch.testing.assert_close(learner.log_prob(noisy, z), before)


def test_losses_are_cross_entropy_and_log_softmax() -> None:
    logits = torch.tensor([[2.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    z = torch.tensor([0, 2])
    expected = -torch.log_softmax(logits, -1)[torch.arange(2), z]
    torch.testing.assert_close(discriminator_loss(logits, z), expected.mean())
    torch.testing.assert_close(skill_log_prob(logits, z), -expected)
    assert skill_log_prob(logits, z)[1].item() == pytest.approx(-math.log(3))


def _some_updates(learner: DiscriminatorLearner, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(3):
        z = rng.integers(4, size=16)
        out.append(learner.update(_episodes(z, rng, "actions"), torch.as_tensor(z)))
    return out


def test_same_seed_same_results() -> None:
    a, b = (DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=3) for _ in range(2))
    assert _some_updates(a, 0) == _some_updates(b, 0)
    for (name, x), y in zip(a.net.state_dict().items(), b.net.state_dict().values(), strict=True):
        assert torch.equal(x, y), name
    c = DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=4)
    assert not torch.equal(c.net.head[0].weight, a.net.head[0].weight)


def test_state_dict_round_trip_is_exact() -> None:
    original = DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=0)
    _some_updates(original, 0)
    saved = original.state_dict()
    restored = DiscriminatorLearner(LAYOUT, ACT_DIM, 4, seed=1)
    restored.load_state_dict(saved)
    assert _some_updates(original, 1) == _some_updates(restored, 1)
    for x, y in zip(original.net.parameters(), restored.net.parameters(), strict=True):
        assert torch.equal(x, y)
    assert not torch.equal(saved["net"]["head.0.weight"], original.net.head[0].weight)


# --------------------------------------------------------------------------- episode buffer


def _add(buffer: TrajectoryBuffer, steps: int, tag: float) -> None:
    buffer.add(obs=np.full((steps + 1, LAYOUT.flat_dim), tag), actions=np.full((steps, 3), tag),
               rewards=np.full(steps, tag), z=int(tag), params={"tag": tag},
               generator_log_prob=-tag, discounted_return=2 * tag)


def test_buffer_pads_masks_and_forgets_the_oldest() -> None:
    buffer = TrajectoryBuffer(capacity=3, obs_dim=LAYOUT.flat_dim, act_dim=3, horizon=HORIZON)
    for tag, steps in enumerate([20, 4, 0, 7]):
        _add(buffer, steps, float(tag))
    assert len(buffer) == 3
    batch = buffer.batch(np.arange(3))
    assert sorted(batch.z.tolist()) == [1, 2, 3]
    by_tag = {int(z): i for i, z in enumerate(batch.z.tolist())}
    i = by_tag[3]
    assert batch.trajectories["step_mask"][i].sum().item() == 7
    assert torch.all(batch.trajectories["actions"][i, :7] == 3.0)
    assert torch.all(batch.trajectories["actions"][i, 7:] == 0.0)
    assert torch.all(batch.trajectories["obs"][i, :8] == 3.0)
    assert torch.all(batch.trajectories["obs"][i, 8:] == 0.0)
    assert batch.trajectories["step_mask"][by_tag[2]].sum().item() == 0
    assert batch.params[i] == {"tag": 3.0}
    assert batch.generator_log_prob[i].item() == -3.0 and batch.discounted_return[i].item() == 6.0
    with pytest.raises(ValueError):
        _add(buffer, HORIZON + 1, 9.0)


def test_buffer_keeps_verdicts_and_knows_its_most_recent_episodes() -> None:
    buffer = TrajectoryBuffer(capacity=4, obs_dim=LAYOUT.flat_dim, act_dim=3, horizon=HORIZON)
    for tag in range(6):
        _add(buffer, 2, float(tag))
        buffer.set_verdict(int(buffer.recent(1)[0]), -float(tag), correct=tag % 2 == 0)
    recent = buffer.batch(buffer.recent(3))
    assert recent.z.tolist() == [3, 4, 5]                     # oldest first, across the wrap
    assert recent.log_q.tolist() == [-3.0, -4.0, -5.0]
    assert recent.correct.tolist() == [0.0, 1.0, 0.0]
    assert buffer.batch(buffer.recent(10)).z.tolist() == [2, 3, 4, 5]


def test_buffer_sampling_is_seeded_and_state_round_trips() -> None:
    buffer = TrajectoryBuffer(capacity=8, obs_dim=LAYOUT.flat_dim, act_dim=3, horizon=HORIZON)
    for tag in range(10):
        _add(buffer, tag + 1, float(tag))
    first = buffer.sample(5, np.random.default_rng(0))
    again = buffer.sample(5, np.random.default_rng(0))
    assert torch.equal(first.z, again.z) and len(set(first.z.tolist())) == 5
    copy = TrajectoryBuffer(capacity=8, obs_dim=LAYOUT.flat_dim, act_dim=3, horizon=HORIZON)
    copy.load_state_dict(buffer.state_dict())
    _add(buffer, 3, 11.0)
    _add(copy, 3, 11.0)
    x, y = buffer.sample(8, np.random.default_rng(1)), copy.sample(8, np.random.default_rng(1))
    assert x.params == y.params
    for key in x.trajectories:
        assert torch.equal(x.trajectories[key], y.trajectories[key])
    assert torch.equal(x.discounted_return, y.discounted_return)


def test_discounted_return() -> None:
    assert discounted_return(np.array([1.0, 2.0, 4.0]), 0.5) == pytest.approx(1 + 1 + 1)
    assert discounted_return(np.array([]), 0.9) == 0.0
