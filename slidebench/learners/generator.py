"""The task generator g(w|z; theta_g) of SLIDE, its losses and its learner.

Paper, "Procedural Task Generation for Skill Learning": g is a network that takes the skill index z
and predicts the arguments of a distribution for every task parameter: logits of a categorical for a
discrete parameter, a mean and a standard deviation of a Gaussian for a continuous one. "Learning to
Generate Diverse Tasks" and "Automating Diversity Adjustment": g maximises

    J = E[log q(z|tau)] + alpha * H(w|z) + E[sum_t gamma^t r_t]          (Eq. objective_kkt)

and the weight alpha follows alpha* = argmin_alpha E_z[alpha H(w|z) - alpha H_bar]
(Eq. objective_alpha), as SAC tunes its temperature.

Continuous parameters, our reading of "a Gaussian ... for each continuous variable": a Gaussian
truncated to the parameter's range [low, high], in normalised units x = (w - low) / (high - low).
Truncation, not clipping or squashing, because it is the one Gaussian-family choice whose sampling,
log-density and entropy agree exactly and in closed form: clipping puts point masses on the bounds
(no density, so H(w|z) would be wrong), and a sigmoid-squashed Gaussian has no analytic entropy.
A Beta law on [0, 1] would be exact too; the truncated Gaussian keeps the arguments the paper names
(a mean and a standard deviation per continuous parameter).

Entropy units (our choice, as the paper gives none): every continuous parameter's distribution is
measured on its range mapped to [-1, 1] (the range a tanh-squashed policy lives on, and the one SAC's
own entropy target is usually quoted for), so a uniform one has ln 2 nats and a width of 1/2 of the
range costs 0; categorical entropies are in nats. H(w|z) is the sum, so it does not depend on the
physical units of the spec. The largest H(w|z) a space allows (`max_entropy`, every parameter
uniform) is 12.19 nats for PushEnv (3 categoricals, 12 continuous) and 12.86 for TidyEnv
(6 categoricals, 6 continuous): the paper's H_bar = 3 and its whole ablation range 1..5 leave each
skill room to concentrate several parameters on both families. (Measuring continuous parameters on
[0, 1] instead, a uniform one counts 0 nats and the maxima are 3.87 and 8.70: H_bar = 3 then left a
PushEnv skill 0.87 nats to shed, less than fixing one object's category costs, and H_bar = 4, 5 were
infeasible there.) The samplers and densities still work on x in [0, 1]; the change of variable
y = 2x - 1 adds ln 2 to each continuous entropy and subtracts it from each log-density.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Distribution, constraints

from slidebench.envs.spec import Params, TaskSpace
from slidebench.learners.nets import NetworkConfig, mlp

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_SQRT_2PI_E = 0.5 * math.log(2.0 * math.pi * math.e)
# log of the width of the interval continuous parameters are measured on ([-1, 1]; module doc).
_LOG_UNIT_WIDTH = math.log(2.0)

# Bounds of the truncated Gaussian's std in normalised units; our choice. The floor keeps the
# density finite (entropy >= about -5.5 nats per parameter, a width of ~0.1% of the range); the
# ceiling is uniform to within 5e-5 nats while the std stays trainable through its sigmoid.
_MIN_STD = 1e-3
_MAX_STD = 4.0
# The std every skill starts from (our choice): near uniform (-7e-4 nats per parameter) so the
# generator first explores the whole space, as the paper asks ("Automating Diversity Adjustment"),
# yet away from the ceiling where the sigmoid would saturate.
_INIT_STD = 1.0


def _std_normal_cdf(x: torch.Tensor) -> torch.Tensor:
    return 0.5 * (1.0 + torch.erf(x * (1.0 / math.sqrt(2.0))))


def _std_normal_log_pdf(x: torch.Tensor) -> torch.Tensor:
    return -0.5 * x * x - _LOG_SQRT_2PI


class TruncatedUnitNormal(Distribution):
    """Normal(loc, scale) restricted to [0, 1]: exact log-density, entropy and inverse CDF.

    `loc` must lie in [0, 1] (the generator's sigmoid ensures it), so the mass kept by the
    truncation is at least Phi(1 / (2 scale)) - 1/2 (0.05 at the largest scale) and its logarithm
    is computed without cancellation. `icdf` works in float64 so that tails beyond the float32
    resolution of the CDF are still sampled.
    """

    arg_constraints = {"loc": constraints.unit_interval, "scale": constraints.positive}
    support = constraints.unit_interval

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor,
                 validate_args: bool | None = None) -> None:
        self.loc, self.scale = torch.broadcast_tensors(loc, scale)
        self._alpha = -self.loc / self.scale
        self._beta = (1.0 - self.loc) / self.scale
        self._mass = _std_normal_cdf(self._beta) - _std_normal_cdf(self._alpha)
        super().__init__(self.loc.shape, validate_args=validate_args)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        if self._validate_args:
            self._validate_sample(value)
        standard = (value - self.loc) / self.scale
        return _std_normal_log_pdf(standard) - self.scale.log() - self._mass.log()

    def entropy(self) -> torch.Tensor:
        edge = (self._alpha * _std_normal_log_pdf(self._alpha).exp()
                - self._beta * _std_normal_log_pdf(self._beta).exp())
        return _LOG_SQRT_2PI_E + self.scale.log() + self._mass.log() + edge / (2.0 * self._mass)

    def icdf(self, value: torch.Tensor) -> torch.Tensor:
        """The quantile at `value` in [0, 1], as float64, clamped into the support."""
        loc, scale = self.loc.double(), self.scale.double()
        low = _std_normal_cdf(-loc / scale)
        mass = _std_normal_cdf((1.0 - loc) / scale) - low
        p = low + value.double() * mass
        standard = math.sqrt(2.0) * torch.erfinv(2.0 * p - 1.0)
        return (loc + scale * standard).clamp(0.0, 1.0)


def max_entropy(space: TaskSpace) -> float:
    """The largest H(w|z) in our units (module doc): every parameter uniform, ln 2 nats for each
    continuous one, ln(choices) for each categorical one."""
    return float(sum(math.log(len(p.choices)) if p.kind == "categorical" else _LOG_UNIT_WIDTH
                     for p in space.parameters))


# Logit of a choice a categorical parameter does not have, in the padded [.., max_choices] layout.
_ABSENT_LOGIT = -1e9


class _SpaceLayout:
    """Where each task parameter sits in the generator's grouped tensors (built once per space)."""

    def __init__(self, space: TaskSpace) -> None:
        self.names = space.names
        self.categorical = [p for p in space.parameters if p.kind == "categorical"]
        self.continuous = [p for p in space.parameters if p.kind == "continuous"]
        self.n_choices = torch.tensor([len(p.choices) for p in self.categorical], dtype=torch.long)
        self.max_choices = max([len(p.choices) for p in self.categorical], default=1)
        self.choice_index = [{c: i for i, c in enumerate(p.choices)} for p in self.categorical]
        self.logit_slots = torch.tensor([i * self.max_choices + k
                                         for i, p in enumerate(self.categorical)
                                         for k in range(len(p.choices))], dtype=torch.long)
        self.low = np.array([p.low for p in self.continuous])
        self.high = np.array([p.high for p in self.continuous])
        self.n_logits = len(self.logit_slots)
        self.n_outputs = self.n_logits + 2 * len(self.continuous)


class TaskDistribution:
    """g(.|z) for a batch of B skills; parameters are independent given z.

    The categorical parameters are held together as log-probabilities [B, n_categorical,
    max_choices] (absent choices have probability 0), the continuous ones as one
    TruncatedUnitNormal [B, n_continuous] of x = (w - low) / (high - low), so entropy, log-prob
    and sampling cost a few tensor operations whatever the number of parameters.
    """

    def __init__(self, layout: _SpaceLayout, log_probs: torch.Tensor,
                 continuous: TruncatedUnitNormal) -> None:
        self.layout = layout
        self.log_probs = log_probs
        self.continuous = continuous

    def entropy(self) -> torch.Tensor:
        """H(w|z) [B] in our units (module doc): the sum of the per-parameter entropies."""
        p_log_p = self.log_probs.exp() * self.log_probs.clamp(min=_ABSENT_LOGIT)
        continuous = self.continuous.entropy() + _LOG_UNIT_WIDTH
        return -p_log_p.sum((-1, -2)) + continuous.sum(-1)

    def log_prob(self, params: Sequence[Mapping[str, Any]]) -> torch.Tensor:
        """log g(w|z) [B] of one parameter dict per row."""
        layout = self.layout
        device = self.log_probs.device
        index = torch.tensor([[lookup[w[p.name]] for p, lookup in
                               zip(layout.categorical, layout.choice_index, strict=True)]
                              for w in params], dtype=torch.long, device=device)
        values = np.array([[float(w[p.name]) for p in layout.continuous] for w in params])
        # rounding can put x a hair outside [0, 1]; the clamp keeps it in the support
        x = torch.as_tensor((values.reshape(len(params), -1) - layout.low)
                            / (layout.high - layout.low), dtype=torch.float32, device=device)
        categorical = self.log_probs.gather(-1, index.reshape(len(params), -1, 1)).sum((-1, -2))
        continuous = self.continuous.log_prob(x.clamp(0.0, 1.0)) - _LOG_UNIT_WIDTH
        return categorical + continuous.sum(-1)

    def sample(self, rng: np.random.Generator) -> list[Params]:
        """One w per row by the inverse CDF of uniforms from `rng`: python str / float values."""
        layout = self.layout
        batch, n_categorical, _ = self.log_probs.shape
        u = torch.as_tensor(rng.random((batch, n_categorical + len(layout.continuous))))
        with torch.no_grad():
            cdf = self.log_probs.double().exp().cumsum(-1).cpu()
            above = (cdf < u[:, :n_categorical, None]).sum(-1)
            index = torch.minimum(above, layout.n_choices - 1).tolist()
            x = self.continuous.icdf(u[:, n_categorical:].to(self.log_probs.device)).cpu().numpy()
        values = np.clip(layout.low + (layout.high - layout.low) * x, layout.low, layout.high)
        params = []
        for row_index, row_values in zip(index, values.tolist(), strict=True):
            w = {p.name: p.choices[k] for p, k in zip(layout.categorical, row_index, strict=True)}
            w.update(zip((p.name for p in layout.continuous), row_values, strict=True))
            params.append({name: w[name] for name in layout.names})
        return params

    def marginals(self) -> dict[str, Distribution]:
        """The per-parameter distributions: Categorical, or TruncatedUnitNormal of x."""
        layout = self.layout
        out: dict[str, Distribution] = {}
        for i, p in enumerate(layout.categorical):
            out[p.name] = Categorical(logits=self.log_probs[:, i, :len(p.choices)])
        for j, p in enumerate(layout.continuous):
            out[p.name] = TruncatedUnitNormal(self.continuous.loc[:, j],
                                              self.continuous.scale[:, j])
        return {name: out[name] for name in layout.names}


class TaskGenerator(nn.Module):
    """g(w|z): one-hot skill -> MLP (64-unit layers, paper) -> a distribution per task parameter.

    Every skill starts from the same near-uniform distribution (zero output weights; our choice,
    see `_INIT_STD`). Sampling draws uniforms from an explicit numpy Generator and maps them
    through each parameter's inverse CDF, so the same rng gives the same tasks.
    """

    def __init__(self, space: TaskSpace, n_skills: int, hidden: int = 64) -> None:
        super().__init__()
        self.space = space
        self.n_skills = n_skills
        self.layout = _SpaceLayout(space)
        self.net = mlp(n_skills, hidden, self.layout.n_outputs)
        head = cast(nn.Linear, self.net[-1])
        fraction = math.log(_INIT_STD / _MIN_STD) / math.log(_MAX_STD / _MIN_STD)
        with torch.no_grad():
            head.weight.zero_()
            head.bias.zero_()
            head.bias[self.layout.n_logits + len(self.layout.continuous):] = math.log(
                fraction / (1.0 - fraction))                          # std = _INIT_STD

    @property
    def max_entropy(self) -> float:
        return max_entropy(self.space)

    def task_distribution(self, z: torch.Tensor) -> TaskDistribution:
        """g(.|z) for skills z [B], grouped for fast entropy, log-prob and sampling."""
        layout = self.layout
        device = cast(nn.Linear, self.net[0]).weight.device
        out = self.net(nn.functional.one_hot(z.to(device).long(), self.n_skills).float())
        logits, loc_raw, std_raw = out.split(
            [layout.n_logits, len(layout.continuous), len(layout.continuous)], dim=-1)
        padded = torch.full((len(out), len(layout.categorical) * layout.max_choices),
                            _ABSENT_LOGIT, device=device)
        padded = padded.index_copy(1, layout.logit_slots.to(device), logits)
        log_probs = padded.reshape(len(out), len(layout.categorical), layout.max_choices)
        log_probs = log_probs.log_softmax(-1)
        scale = (math.log(_MIN_STD) + math.log(_MAX_STD / _MIN_STD) * torch.sigmoid(std_raw)).exp()
        return TaskDistribution(layout, log_probs, TruncatedUnitNormal(torch.sigmoid(loc_raw), scale))

    def distributions(self, z: torch.Tensor) -> dict[str, Distribution]:
        """Per-parameter distributions for skills z [B]: Categorical, or TruncatedUnitNormal(x)."""
        return self.task_distribution(z).marginals()

    def entropy(self, z: torch.Tensor) -> torch.Tensor:
        """H(w|z) [B]: the sum of per-parameter entropies (parameters are independent given z)."""
        return self.task_distribution(z).entropy()

    def log_prob(self, z: torch.Tensor, params: Sequence[Mapping[str, Any]]) -> torch.Tensor:
        """log g(w|z) [B] of one parameter dict per skill index, in our units (module doc)."""
        return self.task_distribution(z).log_prob(params)

    def sample(self, z: torch.Tensor, rng: np.random.Generator
               ) -> tuple[list[Params], torch.Tensor, torch.Tensor]:
        """w ~ g(.|z) for every z [B]: (parameter dicts, log g(w|z) [B], H(w|z) [B])."""
        dist = self.task_distribution(z)
        params = dist.sample(rng)
        return params, dist.log_prob(params), dist.entropy()

    def as_params_callable(self, z: int) -> Callable[[np.random.Generator], Params]:
        """rng -> one w ~ g(.|z) as a python dict: the `params=` of an episode for skill z.

        The distribution is a snapshot of g at the time of the call, so an episode scheduled now
        follows the generator as it is now even if g is updated before the env resets.
        """
        with torch.no_grad():
            dist = self.task_distribution(torch.tensor([z]))
        return lambda rng: dist.sample(rng)[0]


# --------------------------------------------------------------------------- losses


def generator_score(log_q: torch.Tensor, discounted_return: torch.Tensor,
                    use_inter_skill_diversity: bool, use_feasibility: bool,
                    feasibility_weight: float = 1.0) -> torch.Tensor:
    """The per-episode part of J reaching theta_g by REINFORCE:
    log q(z|tau) + feasibility_weight * sum gamma^t r_t.

    Either term can be switched off for the ablations of the paper ("Ablation Study").
    """
    score = torch.zeros_like(discounted_return, dtype=torch.float32)
    if use_inter_skill_diversity:
        score = score + log_q
    if use_feasibility:
        score = score + feasibility_weight * discounted_return
    return score


def importance_weight(log_prob: torch.Tensor, behaviour_log_prob: torch.Tensor,
                      clip: float) -> torch.Tensor:
    """min(g(w|z) / g_old(w|z), clip), detached: corrects REINFORCE for replayed episodes.

    Our choice: g's batches come from a short window of recent episodes (SlideConfig
    `generator_window`), drawn from slightly older generators; the ratio corrects for g's change
    since, and truncation bounds the variance the ratio of a 12-15-dimensional density could add.
    Nothing corrects for the skill policy's change over the window: keeping it short is what bounds
    that staleness.
    """
    return (log_prob - behaviour_log_prob).detach().exp().clamp(max=clip)


def leave_one_out_baseline(z: torch.Tensor, score: torch.Tensor, n_skills: int) -> torch.Tensor:
    """b_i [N]: the mean score of the other episodes of skill z_i among these N (or, for a skill
    with no other episode here, of all other episodes; 0 advantage when N = 1).

    No b_i contains episode i's own score, so b_i is independent of w_i and E[b_i grad log g(w_i|z)]
    = 0: the baseline removes the between-skill variance without biasing the gradient.
    """
    n = len(score)
    if n == 1:
        return score.clone()
    sums = torch.zeros(n_skills, dtype=score.dtype, device=score.device).index_add_(0, z, score)
    counts = torch.bincount(z, minlength=n_skills)[z]
    own = (sums[z] - score) / (counts - 1).clamp(min=1)
    everyone = (score.sum() - score) / (n - 1)
    return torch.where(counts > 1, own, everyone)


def generator_loss(log_prob: torch.Tensor, entropy: torch.Tensor, score: torch.Tensor,
                   baseline: torch.Tensor, alpha: float | torch.Tensor,
                   weight: torch.Tensor | None = None) -> torch.Tensor:
    """-J for theta_g: the score-function (REINFORCE) estimator with a baseline, plus alpha*H.

    The score (log q(z|tau) and/or the return) depends on w only through the sampled episode, so
    its gradient is E[(score - baseline) grad log g(w|z)]; H(w|z) is analytic, so its gradient is
    exact. `log_prob`, `score`, `baseline`, `weight` are per episode [B]; `entropy` may be over any
    set of skills (the learner passes all of them). alpha is a constant here (it has its own loss).
    """
    advantage = (score - baseline).detach()
    if weight is not None:
        advantage = advantage * weight.detach()
    alpha = torch.as_tensor(alpha).detach()
    return -(advantage * log_prob).mean() - alpha * entropy.mean()


def alpha_loss(log_alpha: torch.Tensor, entropy: torch.Tensor,
               target_entropy: float) -> torch.Tensor:
    """E_z[alpha (H(w|z) - H_bar)] with alpha = exp(log_alpha) (paper, Eq. objective_alpha).

    Minimising it lowers alpha while the generator is more diverse than H_bar and raises it while
    it is less, as SAC's temperature loss does; the log keeps alpha positive.
    """
    return (log_alpha.exp() * (entropy.detach() - target_entropy)).mean()


# --------------------------------------------------------------------------- learner


@dataclass(frozen=True)
class GeneratorConfig(NetworkConfig):
    """Hyper-parameters of the task generator's learner (`lr` is theta_g's; `betas` and `eps`
    serve theta_g and alpha)."""

    batch_size: int = 128
    """Episodes per generator update, for the caller's minibatches (paper: batch size 128)."""
    target_entropy: float = 3.0
    """H_bar in our units (module doc; paper, "Automating Diversity Adjustment": 3)."""
    initial_alpha: float = 1.0
    """Starting weight of H(w|z); our choice, SAC's usual starting temperature."""
    alpha_lr: float = 3e-4
    """Adam learning rate for log alpha; our choice, the paper's single learning rate."""
    use_inter_skill_diversity: bool = True
    """Keep E[log q(z|tau)] in J (off for the ablation without inter-skill diversity)."""
    use_intra_skill_diversity: bool = True
    """Keep alpha H(w|z) in J and tune alpha (off: alpha = 0, the ablation without it)."""
    use_feasibility: bool = True
    """Keep E[sum gamma^t r_t] in J (off for the ablation without feasibility)."""
    feasibility_weight: float = 1.0
    """The feasibility term's weight in J (paper, eq. 2: an unweighted sum). Its scale against
    log q(z|tau) (0 to -log K nats) depends on the reward's units, which the paper does not give:
    ours pay 5 per metre of progress (tasks/README.md), so an episode's return is ~0.01-1."""
    baseline: Literal["leave_one_out", "none"] = "leave_one_out"
    """REINFORCE baseline. "leave_one_out" (our choice): for each episode, the mean score of the
    other episodes of its skill in the generator's window (`leave_one_out_baseline`). The score
    differs most between skills (log q and the returns are properties of the skill), so a per-skill
    mean removes the variance a global mean leaves, and leaving the episode out keeps the estimator
    unbiased (a running mean over replayed batches would contain the episode itself)."""
    importance_clip: float = 2.0
    """Truncation of the importance weight g(w|z) / g_old(w|z) of replayed episodes; our choice."""


class GeneratorLearner:
    """Owns g, log alpha and their Adam optimisers; one update per call."""

    def __init__(self, space: TaskSpace, n_skills: int, cfg: GeneratorConfig | None = None,
                 seed: int = 0) -> None:
        self.cfg = cfg or GeneratorConfig()
        self.device = torch.device(self.cfg.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.model = TaskGenerator(space, n_skills, self.cfg.hidden).to(self.device)
        self.log_alpha = torch.tensor(math.log(self.cfg.initial_alpha), device=self.device,
                                      requires_grad=True)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr,
                                          betas=self.cfg.betas, eps=self.cfg.eps, fused=True)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=self.cfg.alpha_lr,
                                                betas=self.cfg.betas, eps=self.cfg.eps, fused=True)

    @property
    def alpha(self) -> float:
        """The weight of H(w|z) in J now (0 when the intra-skill term is switched off)."""
        return math.exp(self.log_alpha.item()) if self.cfg.use_intra_skill_diversity else 0.0

    def update(self, z: torch.Tensor, params: Sequence[Mapping[str, Any]], log_q: torch.Tensor,
               discounted_return: torch.Tensor, behaviour_log_prob: torch.Tensor,
               index: torch.Tensor | None = None) -> dict[str, float]:
        """One step on theta_g (and alpha) from a batch of episodes of a window.

        The first five arguments describe the N episodes of the window: z [N] their skills,
        params the task parameters w they ran in, log_q [N] log q(z|tau) scored by a discriminator
        that had not trained on them, discounted_return [N] sum_t gamma^t r_t, behaviour_log_prob
        [N] log g(w|z) when w was drawn. `index` [B] picks the batch the gradient is taken on (all
        N when None); the baseline of each is the leave-one-out mean over the window. H(w|z) and
        the alpha loss are averaged over all skills (an exact E_z under the uniform prior p(z),
        since H is analytic; our choice).
        """
        cfg = self.cfg
        n_skills = self.model.n_skills
        z = torch.as_tensor(z, device=self.device).long()
        log_q = torch.as_tensor(log_q, device=self.device).float()
        returns = torch.as_tensor(discounted_return, device=self.device).float()
        behaviour = torch.as_tensor(behaviour_log_prob, device=self.device).float()
        rows = (torch.arange(len(z), device=self.device) if index is None
                else torch.as_tensor(index, device=self.device).long())

        score = generator_score(log_q, returns, cfg.use_inter_skill_diversity,
                                cfg.use_feasibility, cfg.feasibility_weight)
        baseline = (leave_one_out_baseline(z, score, n_skills) if cfg.baseline == "leave_one_out"
                    else torch.zeros_like(score))
        score, baseline, z, behaviour = score[rows], baseline[rows], z[rows], behaviour[rows]
        log_prob = self.model.log_prob(z, [params[i] for i in rows.tolist()])
        weight = importance_weight(log_prob, behaviour, cfg.importance_clip)
        entropy = self.model.entropy(torch.arange(n_skills, device=self.device))
        alpha = self.alpha
        loss = generator_loss(log_prob, entropy, score, baseline, alpha, weight)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()

        metrics = {"loss": loss.item(), "alpha": alpha}
        if cfg.use_intra_skill_diversity:
            a_loss = alpha_loss(self.log_alpha, entropy, cfg.target_entropy)
            self.alpha_optimizer.zero_grad(set_to_none=True)
            a_loss.backward()
            self.alpha_optimizer.step()
            metrics["alpha_loss"] = a_loss.item()
        advantage = score - baseline
        metrics.update({
            "entropy": entropy.mean().item(),
            "entropy_min": entropy.min().item(),
            "entropy_max": entropy.max().item(),
            "entropy_uniform": self.model.max_entropy,
            "score": score.mean().item(),
            "advantage_mean": advantage.mean().item(),
            "advantage_std": advantage.std(correction=0).item(),
            "log_prob": log_prob.mean().item(),
            "importance_weight": weight.mean().item(),
        })
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep copy) of all an update depends on: weights, log alpha, both
        optimisers."""
        return copy.deepcopy({
            "generator": self.model.state_dict(),
            "log_alpha": self.log_alpha.detach(),
            "optimizer": self.optimizer.state_dict(),
            "alpha_optimizer": self.alpha_optimizer.state_dict(),
        })

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.model.load_state_dict(state["generator"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])

