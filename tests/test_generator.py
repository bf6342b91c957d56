"""Behaviour of the task generator g(w|z): valid samples, exact densities and entropies, learning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats

from slidebench.envs.spec import Parameter, TaskSpace, families, task_space
from slidebench.learners.generator import (
    GeneratorConfig,
    GeneratorLearner,
    TaskGenerator,
    TruncatedUnitNormal,
    alpha_loss,
    generator_loss,
    generator_score,
    importance_weight,
    leave_one_out_baseline,
    max_entropy,
)

torch.set_num_threads(1)


def _spread(generator: TaskGenerator, scale: float, seed: int = 0) -> TaskGenerator:
    """Random output weights: skills far from uniform, some means and stds at their bounds."""
    g = torch.Generator().manual_seed(seed)
    head = generator.net[-1]
    with torch.no_grad():
        head.weight.copy_(scale * torch.randn(head.weight.shape, generator=g))
        head.bias.copy_(scale * torch.randn(head.bias.shape, generator=g))
    return generator


def _narrow(generator: TaskGenerator, seed: int = 0) -> TaskGenerator:
    """A low-entropy start, not saturated: first choices favoured, stds ~6% of each range."""
    g = torch.Generator().manual_seed(seed)
    layout, head = generator.layout, generator.net[-1]
    with torch.no_grad():
        head.weight.copy_(0.1 * torch.randn(head.weight.shape, generator=g))
        head.bias.zero_()
        first_choices = torch.cumsum(torch.tensor([0] + [len(p.choices) for p in
                                                         layout.categorical[:-1]]), 0)
        head.bias[first_choices] = 3.0
        head.bias[layout.n_logits + len(layout.continuous):] = 0.0
    return generator


def _normalised(space: TaskSpace, w: dict, name: str) -> float:
    p = space[name]
    return (w[name] - p.low) / (p.high - p.low)


# --------------------------------------------------------------------------- the distribution


@pytest.mark.parametrize(("loc", "scale"), [
    (0.5, 4.0), (0.5, 1.0), (0.3, 0.05), (0.0, 1e-3), (1.0, 1e-3), (0.0, 0.2), (0.97, 0.3),
])
def test_truncated_normal_matches_scipy(loc: float, scale: float) -> None:
    dist = TruncatedUnitNormal(torch.tensor(loc), torch.tensor(scale))
    ref = stats.truncnorm(-loc / scale, (1 - loc) / scale, loc=loc, scale=scale)
    grid = np.clip(loc + scale * np.linspace(-3, 3, 13), 0, 1)
    np.testing.assert_allclose(dist.log_prob(torch.tensor(grid, dtype=torch.float32)).numpy(),
                               ref.logpdf(grid), rtol=1e-4, atol=1e-4)
    assert dist.entropy().item() == pytest.approx(ref.entropy(), abs=1e-5)
    draws = dist.icdf(torch.as_tensor(np.random.default_rng(0).random(4000))).numpy()
    assert draws.min() >= 0.0 and draws.max() <= 1.0
    assert stats.kstest(draws, ref.cdf).pvalue > 1e-3


def test_uniform_is_the_entropy_ceiling() -> None:
    wide = TruncatedUnitNormal(torch.tensor(0.5), torch.tensor(4.0))
    assert -5e-5 < wide.entropy().item() <= 0.0


# --------------------------------------------------------------------------- the generator


def test_max_entropy_counts_choices_and_ln2_per_continuous_parameter() -> None:
    """Continuous parameters are measured on [-1, 1]: a uniform one is ln 2 nats, so both families
    leave every H_bar of the paper's ablation (1..5) feasible with room to spare."""
    push, tidy = max_entropy(task_space("PushEnv")), max_entropy(task_space("TidyEnv"))
    assert push == pytest.approx(math.log(3) + 2 * math.log(4) + 12 * math.log(2))
    assert tidy == pytest.approx(math.log(3) + 2 * math.log(4) + 3 * math.log(5) + 6 * math.log(2))
    assert min(push, tidy) > 5.0 + 6.0


def test_continuous_entropy_and_density_are_on_the_minus_one_one_range() -> None:
    """A near-uniform skill reaches ln 2 per continuous parameter, and its log-density of any w is
    -ln 2 per continuous parameter (plus the categorical terms)."""
    space = TaskSpace("toy", (Parameter("x", "continuous", "a length", low=0.0, high=10.0),))
    generator = TaskGenerator(space, n_skills=1)
    with torch.no_grad():
        generator.net[-1].bias[1] = 20.0                       # std at its ceiling: uniform
        entropy = generator.entropy(torch.zeros(1, dtype=torch.long))
        log_prob = generator.log_prob(torch.zeros(1, dtype=torch.long), [{"x": 3.0}])
    assert entropy.item() == pytest.approx(math.log(2.0), abs=1e-4)
    assert log_prob.item() == pytest.approx(-math.log(2.0), abs=3e-3)     # std 4: ~uniform


@pytest.mark.parametrize("family", families())
def test_new_generator_starts_near_uniform(family: str) -> None:
    generator = TaskGenerator(task_space(family), n_skills=5)
    entropy = generator.entropy(torch.arange(5))
    assert torch.all(entropy <= generator.max_entropy)
    assert torch.all(entropy > generator.max_entropy - 0.01)


@pytest.mark.parametrize("family", families())
@pytest.mark.parametrize("scale", [0.0, 3.0, 30.0])
def test_samples_always_validate(family: str, scale: float) -> None:
    space = task_space(family)
    generator = _spread(TaskGenerator(space, n_skills=6), scale, seed=1)
    rng = np.random.default_rng(0)
    z = torch.as_tensor(rng.integers(6, size=1500))
    with torch.no_grad():
        params, log_prob, entropy = generator.sample(z, rng)
    for w in params:
        assert space.validate(w) == w
        assert all(isinstance(v, str | float) for v in w.values())
    assert torch.all(torch.isfinite(log_prob)) and torch.all(torch.isfinite(entropy))
    for skill in range(6):
        draw = generator.as_params_callable(skill)
        for _ in range(20):
            w = draw(rng)
            assert space.validate(w) == w


@pytest.mark.parametrize("family", families())
def test_sample_log_prob_is_the_distributions_log_prob(family: str) -> None:
    space = task_space(family)
    generator = _spread(TaskGenerator(space, n_skills=4), 2.0)
    z = torch.arange(4).repeat(50)
    with torch.no_grad():
        params, log_prob, entropy = generator.sample(z, np.random.default_rng(3))
        dists = generator.distributions(z)
        by_hand = torch.zeros(len(z))
        for p in space.parameters:
            if p.kind == "categorical":
                value = torch.tensor([p.choices.index(w[p.name]) for w in params])
            else:   # the marginal is of x in [0, 1]; log g is of 2x - 1 in [-1, 1]
                value = torch.tensor([_normalised(space, w, p.name) for w in params])
                by_hand -= math.log(2.0)
            by_hand += dists[p.name].log_prob(value)
    torch.testing.assert_close(log_prob, by_hand)
    torch.testing.assert_close(generator.log_prob(z, params).detach(), log_prob)
    torch.testing.assert_close(entropy, generator.entropy(z).detach())


@pytest.mark.parametrize("family", families())
def test_entropy_matches_monte_carlo(family: str) -> None:
    generator = _spread(TaskGenerator(task_space(family), n_skills=3), 1.5, seed=2)
    n = 20000
    for skill in range(3):
        with torch.no_grad():
            _, log_prob, entropy = generator.sample(torch.full((n,), skill),
                                                    np.random.default_rng(skill))
        estimate = -log_prob.double().mean().item()
        standard_error = log_prob.double().std().item() / math.sqrt(n)
        assert abs(estimate - entropy[0].item()) < 4 * standard_error + 1e-3


def test_as_params_callable_follows_the_skill_and_the_rng() -> None:
    space = task_space("PushEnv")
    generator = _spread(TaskGenerator(space, n_skills=2), 3.0)
    draw = generator.as_params_callable(1)
    first = [draw(np.random.default_rng(7)) for _ in range(2)]
    assert first[0] == first[1]
    with torch.no_grad():
        reference, _, _ = generator.sample(torch.tensor([1]), np.random.default_rng(7))
    assert first[0] == reference[0]


# --------------------------------------------------------------------------- losses


def test_generator_score_switches() -> None:
    log_q, ret = torch.tensor([-1.0, -2.0]), torch.tensor([3.0, 5.0])
    torch.testing.assert_close(generator_score(log_q, ret, True, True), torch.tensor([2.0, 3.0]))
    torch.testing.assert_close(generator_score(log_q, ret, True, False), log_q)
    torch.testing.assert_close(generator_score(log_q, ret, False, True), ret)
    torch.testing.assert_close(generator_score(log_q, ret, False, False), torch.zeros(2))
    torch.testing.assert_close(generator_score(log_q, ret, True, True, 10.0), log_q + 10.0 * ret)


def test_generator_loss_is_reinforce_plus_entropy() -> None:
    log_prob = torch.tensor([-1.0, -2.0], requires_grad=True)
    entropy = torch.tensor([1.5, 0.5, 1.0], requires_grad=True)
    score = torch.tensor([2.0, -1.0], requires_grad=True)
    loss = generator_loss(log_prob, entropy, score, torch.tensor([1.0, 1.0]), 0.5,
                          weight=torch.tensor([1.0, 2.0]))
    loss.backward()
    # d(-J)/d log_prob = -(score - baseline) * weight / B; the score itself gets no gradient
    torch.testing.assert_close(log_prob.grad, torch.tensor([-0.5, 2.0]))
    torch.testing.assert_close(entropy.grad, torch.full((3,), -0.5 / 3))
    assert score.grad is None or torch.all(score.grad == 0)


def test_alpha_loss_lowers_alpha_above_target_and_raises_it_below() -> None:
    for entropy, sign in [(torch.tensor([4.0, 5.0]), 1.0), (torch.tensor([1.0, 2.0]), -1.0)]:
        log_alpha = torch.tensor(0.0, requires_grad=True)
        alpha_loss(log_alpha, entropy, 3.0).backward()
        assert math.copysign(1.0, log_alpha.grad.item()) == sign  # gradient descent: -sign


def test_leave_one_out_baseline_never_contains_the_episode_itself() -> None:
    """Per skill: the mean of the skill's other episodes; a skill seen once falls back to the
    mean of all other episodes; changing an episode's score never moves its own baseline."""
    z = torch.tensor([0, 0, 0, 1, 2, 2])
    score = torch.tensor([1.0, 2.0, 6.0, 10.0, -1.0, 3.0])
    b = leave_one_out_baseline(z, score, n_skills=4)
    torch.testing.assert_close(b, torch.tensor([4.0, 3.5, 1.5, 11.0 / 5.0, 3.0, -1.0]))
    for i in range(len(score)):
        moved = score.clone()
        moved[i] += 100.0
        assert leave_one_out_baseline(z, moved, 4)[i] == b[i]
    torch.testing.assert_close(leave_one_out_baseline(torch.tensor([3]), torch.tensor([2.0]), 4),
                               torch.tensor([2.0]))                 # alone: advantage 0


def test_leave_one_out_reinforce_is_unbiased() -> None:
    """Averaged over many draws, the estimator with the leave-one-out baseline matches the exact
    gradient of E[score] for a categorical with a skill-dependent score (a baseline that
    contained the sample would shrink it)."""
    logits = torch.tensor([0.3, -0.2, 0.1], requires_grad=True)
    values = torch.tensor([1.0, 0.0, 3.0])
    exact = torch.autograd.grad((logits.softmax(-1) * values).sum(), logits)[0]
    gen = torch.Generator().manual_seed(0)
    draws, n = 4000, 4
    estimate = torch.zeros(3)
    for _ in range(draws):
        dist = torch.distributions.Categorical(logits=logits)
        sample = torch.multinomial(dist.probs.detach(), n, replacement=True, generator=gen)
        score = values[sample]
        b = leave_one_out_baseline(torch.zeros(n, dtype=torch.long), score, n_skills=1)
        surrogate = ((score - b) * dist.log_prob(sample)).mean()
        estimate += torch.autograd.grad(surrogate, logits)[0] / draws
    torch.testing.assert_close(estimate, exact, atol=0.03, rtol=0.0)


def test_importance_weight_is_truncated_and_detached() -> None:
    log_prob = torch.tensor([0.0, 0.0, 0.0], requires_grad=True)
    w = importance_weight(log_prob, torch.tensor([0.0, 1.0, -5.0]), clip=2.0)
    torch.testing.assert_close(w, torch.tensor([1.0, math.exp(-1.0), 2.0]))
    assert not w.requires_grad


# --------------------------------------------------------------------------- learning


def _toy_score(space: TaskSpace, params: list[dict], pull: float) -> torch.Tensor:
    """+1 per categorical parameter at its first choice, -pull * squared distance of x from 0.3."""
    out = []
    for w in params:
        s = 0.0
        for p in space.parameters:
            if p.kind == "categorical":
                s += float(w[p.name] == p.choices[0])
            else:
                s -= pull * (_normalised(space, w, p.name) - 0.3) ** 2
        out.append(s)
    return torch.tensor(out)


def _train(learner: GeneratorLearner, score_fn, updates: int, seed: int, n_skills: int,
           batch: int = 128) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    history = []
    for _ in range(updates):
        z = torch.as_tensor(rng.integers(n_skills, size=batch))
        with torch.no_grad():
            params, log_prob, _ = learner.model.sample(z, rng)
        history.append(learner.update(z, params, torch.zeros(batch), score_fn(z, params),
                                      log_prob))
    return history


@pytest.mark.parametrize(("target", "pull"), [(3.0, 10.0), (-3.0, 30.0)])
def test_alpha_holds_entropy_at_target_against_a_pulling_score(target: float, pull: float
                                                                ) -> None:
    """The SAC-style alpha makes H_bar a floor: with a score that rewards narrow task
    distributions, H(w|z) settles at H_bar (mean over the last 100 of 400 updates, +-0.5 nats)."""
    space = task_space("PushEnv")
    cfg = GeneratorConfig(lr=1e-2, alpha_lr=1e-2, target_entropy=target,
                          use_inter_skill_diversity=False)
    learner = GeneratorLearner(space, 4, cfg, seed=0)
    history = _train(learner, lambda z, p: _toy_score(space, p, pull), 400, seed=0, n_skills=4)
    settled = np.mean([m["entropy"] for m in history[-100:]])
    assert abs(settled - target) < 0.5


def test_entropy_term_alone_raises_entropy_and_alpha_falls() -> None:
    """With only alpha*H(w|z) in J nothing pulls H down: from a narrow start it climbs past H_bar
    (3) to the space's maximum (12.19), and alpha shrinks once H exceeds H_bar."""
    space = task_space("PushEnv")
    cfg = GeneratorConfig(lr=1e-2, alpha_lr=1e-2, target_entropy=3.0,
                          use_inter_skill_diversity=False, use_feasibility=False)
    learner = GeneratorLearner(space, 4, cfg, seed=0)
    _narrow(learner.model)
    start = learner.model.entropy(torch.arange(4)).mean().item()
    assert start < 3.0 - 1.0
    history = _train(learner, lambda z, p: torch.zeros(len(z)), 200, seed=0, n_skills=4, batch=8)
    assert history[-1]["entropy"] > learner.model.max_entropy - 0.05
    crossed = next(i for i, m in enumerate(history) if m["entropy"] > 3.0)
    assert history[-1]["alpha"] < history[crossed]["alpha"]


@pytest.mark.slow
def test_generator_specialises_at_the_papers_target_entropy() -> None:
    """At H_bar = 3 (the paper's value) on PushEnv, with a score that rewards one object category
    per skill and a window of every goal coordinate, g puts >= 0.9 of each skill's probability on
    its category while H(w|z) holds at H_bar (mean of the last 250 updates within 0.5 nats): the
    entropy units leave the room the paper's "concentrated distribution of object types and goal
    locations" needs (with continuous parameters measured on [0, 1] H_bar = 3 left 0.87 nats)."""
    space = task_space("PushEnv")
    category = space["object0_category"]
    favourite = ["can", "box", "dish", "can"]
    goals = [p for p in space.parameters if "goal_x" in p.name or "goal_y" in p.name]

    def score(z: torch.Tensor, params: list[dict]) -> torch.Tensor:
        out = []
        for k, w in zip(z.tolist(), params, strict=True):
            s = 2.0 * float(w[category.name] == favourite[k])
            for j, p in enumerate(goals):
                s += float(abs(_normalised(space, w, p.name) - 0.2 - 0.2 * ((k + j) % 4)) < 0.1)
            out.append(s)
        return torch.tensor(out)

    cfg = GeneratorConfig(lr=3e-3, alpha_lr=3e-3, target_entropy=3.0,
                          use_inter_skill_diversity=False)
    learner = GeneratorLearner(space, 4, cfg, seed=0)
    history = _train(learner, score, 1000, seed=0, n_skills=4)
    with torch.no_grad():
        probs = learner.model.distributions(torch.arange(4))[category.name].probs
    for k, choice in enumerate(favourite):
        assert probs[k, category.choices.index(choice)] >= 0.9
    settled = np.mean([m["entropy"] for m in history[-250:]])
    assert abs(settled - 3.0) < 0.5
    assert history[-1]["entropy_uniform"] == pytest.approx(max_entropy(space))


def test_reinforce_moves_each_skill_toward_its_rewarded_category() -> None:
    space = task_space("PushEnv")
    cfg = GeneratorConfig(lr=1e-2, use_inter_skill_diversity=False,
                          use_intra_skill_diversity=False)
    learner = GeneratorLearner(space, 2, cfg, seed=0)
    favourite = ["box", "dish"]

    def score(z: torch.Tensor, params: list[dict]) -> torch.Tensor:
        return torch.tensor([float(w["object0_category"] == favourite[k])
                             for k, w in zip(z.tolist(), params, strict=True)])

    history = _train(learner, score, 150, seed=0, n_skills=2, batch=64)
    assert all(m["alpha"] == 0.0 for m in history)
    with torch.no_grad():
        probs = learner.model.distributions(torch.arange(2))["object0_category"].probs
    choices = space["object0_category"].choices
    assert probs[0, choices.index("box")] > 0.9
    assert probs[1, choices.index("dish")] > 0.9


# --------------------------------------------------------------------------- state and seeds


def _some_updates(learner: GeneratorLearner, seed: int, updates: int = 3) -> list[dict]:
    space = learner.model.space
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(updates):
        z = torch.as_tensor(rng.integers(3, size=32))
        with torch.no_grad():
            params, log_prob, _ = learner.model.sample(z, rng)
        log_q = torch.as_tensor(-rng.random(32), dtype=torch.float32)
        out.append(learner.update(z, params, log_q, _toy_score(space, params, 1.0), log_prob))
    return out


def _assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            _assert_same_state(a[key], b[key])
        elif isinstance(a[key], torch.Tensor):
            assert torch.equal(a[key], b[key]), key
        elif isinstance(a[key], list):
            assert len(a[key]) == len(b[key])
            for x, y in zip(a[key], b[key], strict=True):
                _assert_same_state({"_": x}, {"_": y})
        else:
            assert a[key] == b[key], key


def test_same_seed_same_results() -> None:
    space = task_space("TidyEnv")
    runs = [GeneratorLearner(space, 3, seed=5) for _ in range(2)]
    assert _some_updates(runs[0], 1) == _some_updates(runs[1], 1)
    _assert_same_state(runs[0].state_dict(), runs[1].state_dict())
    other = GeneratorLearner(space, 3, seed=6)
    assert not torch.equal(other.model.net[0].weight, runs[0].model.net[0].weight)


def test_state_dict_round_trip_is_exact() -> None:
    space = task_space("PushEnv")
    original = GeneratorLearner(space, 3, seed=0)
    _some_updates(original, 1)
    saved = original.state_dict()
    restored = GeneratorLearner(space, 3, seed=99)
    restored.load_state_dict(saved)
    _assert_same_state(restored.state_dict(), saved)
    assert _some_updates(original, 2) == _some_updates(restored, 2)
    _assert_same_state(original.state_dict(), restored.state_dict())
    assert not torch.equal(saved["log_alpha"], original.log_alpha)  # the snapshot did not move
