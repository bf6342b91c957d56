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
Its maximum-entropy limit (std -> infinity) is the uniform law on the range, entropy 0.

Entropies and log-probabilities are in nats of the normalised variable x for continuous parameters,
so H(w|z) does not depend on the units of the spec (metres or centimetres give the same number and
the same H_bar means the same thing for every family); they differ from the physical-unit values by
the constant sum of log(high - low). The largest H(w|z) a space allows is therefore
sum_categorical log(n_choices) (see `max_entropy`): 3.87 nats for PushEnv, 8.70 for TidyEnv, so the
paper's H_bar = 3 is reachable in both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Distribution, constraints

from slidebench.envs.spec import Params, TaskSpace
from slidebench.nets import mlp

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_SQRT_2PI_E = 0.5 * math.log(2.0 * math.pi * math.e)

# Bounds of the truncated Gaussian's std in normalised units; our choice. The floor keeps the
# density finite (entropy >= about -6.2 nats per parameter, a width of ~0.1% of the range); the ceiling is
# wide enough to be uniform to within 5e-5 nats while keeping the std trainable through its sigmoid.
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
    """The largest H(w|z) in normalised nats: every parameter uniform (our units, module doc)."""
    return sum(math.log(len(p.choices)) for p in space.parameters if p.kind == "categorical")


def _head_sizes(space: TaskSpace) -> list[int]:
    """Network outputs per parameter: one logit per choice, or (mean, std) pre-activations."""
    return [len(p.choices) if p.kind == "categorical" else 2 for p in space.parameters]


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
        self.sizes = _head_sizes(space)
        self.net = mlp(n_skills, hidden, sum(self.sizes))
        head = self.net[-1]
        nn.init.zeros_(head.weight)
        bias = torch.zeros(sum(self.sizes))
        fraction = math.log(_INIT_STD / _MIN_STD) / math.log(_MAX_STD / _MIN_STD)
        offset = 0
        for parameter, size in zip(space.parameters, self.sizes, strict=True):
            if parameter.kind == "continuous":
                bias[offset + 1] = math.log(fraction / (1.0 - fraction))  # std = _INIT_STD
            offset += size
        with torch.no_grad():
            head.bias.copy_(bias)

    @property
    def max_entropy(self) -> float:
        return max_entropy(self.space)

    def _device(self) -> torch.device:
        return self.net[0].weight.device

    def distributions(self, z: torch.Tensor) -> dict[str, Distribution]:
        """Per-parameter distributions for skills z [B]: Categorical, or TruncatedUnitNormal(x)."""
        onehot = nn.functional.one_hot(z.to(self._device()).long(), self.n_skills).float()
        out = torch.split(self.net(onehot), self.sizes, dim=-1)
        dists: dict[str, Distribution] = {}
        for parameter, args in zip(self.space.parameters, out, strict=True):
            if parameter.kind == "categorical":
                dists[parameter.name] = Categorical(logits=args)
            else:
                loc = torch.sigmoid(args[..., 0])
                log_std = math.log(_MIN_STD) + math.log(_MAX_STD / _MIN_STD) * torch.sigmoid(
                    args[..., 1])
                dists[parameter.name] = TruncatedUnitNormal(loc, log_std.exp())
        return dists

    def entropy(self, z: torch.Tensor) -> torch.Tensor:
        """H(w|z) [B]: the sum of per-parameter entropies (parameters are independent given z)."""
        return sum(d.entropy() for d in self.distributions(z).values())

    def log_prob(self, z: torch.Tensor, params: Sequence[Mapping[str, Any]]) -> torch.Tensor:
        """log g(w|z) [B] of one parameter dict per skill index, in normalised units."""
        return _log_prob(self.space, self.distributions(z), params, self._device())

    def sample(self, z: torch.Tensor, rng: np.random.Generator
               ) -> tuple[list[Params], torch.Tensor, torch.Tensor]:
        """w ~ g(.|z) for every z [B]: (parameter dicts, log g(w|z) [B], H(w|z) [B])."""
        dists = self.distributions(z)
        params = _draw(self.space, dists, rng.random((len(z), len(self.sizes))))
        entropy = sum(d.entropy() for d in dists.values())
        return params, _log_prob(self.space, dists, params, self._device()), entropy

    def as_params_callable(self, z: int) -> Callable[[np.random.Generator], Params]:
        """rng -> one w ~ g(.|z) as a python dict: the `params=` of an episode for skill z.

        The distribution is a snapshot of g at the time of the call, so an episode scheduled now
        follows the generator as it is now even if g is updated before the env resets.
        """
        with torch.no_grad():
            dists = self.distributions(torch.tensor([z]))

        def draw(rng: np.random.Generator) -> Params:
            return _draw(self.space, dists, rng.random((1, len(self.sizes))))[0]

        return draw


def _draw(space: TaskSpace, dists: Mapping[str, Distribution], uniforms: np.ndarray
          ) -> list[Params]:
    """Inverse-CDF samples from uniforms [B, n_params] as python dicts (str / float values)."""
    u = torch.as_tensor(uniforms, dtype=torch.float64)
    columns: list[list[Any]] = []
    for i, parameter in enumerate(space.parameters):
        dist = dists[parameter.name]
        with torch.no_grad():
            if parameter.kind == "categorical":
                cdf = dist.probs.double().cumsum(-1).cpu()
                index = (cdf < u[:, i:i + 1]).sum(-1).clamp(max=len(parameter.choices) - 1)
                columns.append([parameter.choices[k] for k in index.tolist()])
            else:
                x = dist.icdf(u[:, i].to(dist.loc.device)).cpu()
                span = parameter.high - parameter.low
                columns.append([min(max(parameter.low + span * v, parameter.low), parameter.high)
                                for v in x.tolist()])
    return [dict(zip(space.names, row, strict=True)) for row in zip(*columns, strict=True)]


def _log_prob(space: TaskSpace, dists: Mapping[str, Distribution],
              params: Sequence[Mapping[str, Any]], device: torch.device) -> torch.Tensor:
    """Sum over parameters of log g(w_i|z): the index of a choice, or x = (w - low) / span."""
    terms = []
    for parameter in space.parameters:
        dist = dists[parameter.name]
        if parameter.kind == "categorical":
            value = torch.tensor([parameter.choices.index(w[parameter.name]) for w in params],
                                 device=device)
        else:
            span = parameter.high - parameter.low
            # float32 rounding can put x a hair outside [0, 1]; the clamp keeps it in the support
            value = torch.tensor([(float(w[parameter.name]) - parameter.low) / span
                                  for w in params], device=device).clamp(0.0, 1.0)
        terms.append(dist.log_prob(value))
    return torch.stack(terms).sum(0)


# --------------------------------------------------------------------------- losses


def generator_score(log_q: torch.Tensor, discounted_return: torch.Tensor,
                    use_inter_skill_diversity: bool, use_feasibility: bool) -> torch.Tensor:
    """The per-episode part of J reaching theta_g by REINFORCE: log q(z|tau) + sum gamma^t r_t.

    Either term can be switched off for the ablations of the paper ("Ablation Study").
    """
    score = torch.zeros_like(discounted_return, dtype=torch.float32)
    if use_inter_skill_diversity:
        score = score + log_q
    if use_feasibility:
        score = score + discounted_return
    return score


def importance_weight(log_prob: torch.Tensor, behaviour_log_prob: torch.Tensor,
                      clip: float) -> torch.Tensor:
    """min(g(w|z) / g_old(w|z), clip), detached: corrects REINFORCE for replayed episodes.

    Our choice: the episodes come from a FIFO of recent ones, drawn from slightly older generators;
    truncation bounds the variance the ratio of a 12-15-dimensional density could add.
    """
    return (log_prob - behaviour_log_prob).detach().exp().clamp(max=clip)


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


@dataclass
class GeneratorConfig:
    """Hyper-parameters of the task generator's learner."""

    hidden: int = 64
    """Width of the generator's two hidden layers (paper, "Implementation Details": 64-unit FC)."""
    lr: float = 3e-4
    """Adam learning rate for theta_g (paper, "Implementation Details")."""
    betas: tuple[float, float] = (0.9, 0.999)
    """Adam betas for theta_g and alpha (paper, "Implementation Details")."""
    batch_size: int = 128
    """Episodes per generator update, for the caller's minibatches (paper: batch size 128)."""
    target_entropy: float = 3.0
    """H_bar in normalised nats (paper, "Automating Diversity Adjustment": 3)."""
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
    baseline: Literal["skill_mean", "none"] = "skill_mean"
    """REINFORCE baseline. "skill_mean" (our choice): a running mean of the score per skill, from
    earlier updates only. The score differs most between skills (log q and the returns are
    properties of the skill), so a per-skill mean removes the variance a global mean leaves; taking
    it from earlier batches keeps the estimator unbiased, and with 64 skills and 128 episodes a
    batch holds only ~2 episodes per skill, too few for a within-batch baseline."""
    baseline_rate: float = 0.05
    """Step of the per-skill running mean once a skill has been seen 1/rate times (a plain average
    before that); our choice: memory of ~20 updates, as the score drifts with q and the policy."""
    importance_clip: float = 2.0
    """Truncation of the importance weight g(w|z) / g_old(w|z) of replayed episodes; our choice."""
    device: str = "cpu"
    """Torch device of the generator and alpha."""


class GeneratorLearner:
    """Owns g, log alpha, their Adam optimisers and the per-skill baselines; one update per call."""

    def __init__(self, space: TaskSpace, n_skills: int, cfg: GeneratorConfig | None = None,
                 seed: int = 0) -> None:
        self.cfg = cfg or GeneratorConfig()
        self.device = torch.device(self.cfg.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.generator = TaskGenerator(space, n_skills, self.cfg.hidden).to(self.device)
        self.log_alpha = torch.tensor(math.log(self.cfg.initial_alpha), device=self.device,
                                      requires_grad=True)
        self.optimizer = torch.optim.Adam(self.generator.parameters(), lr=self.cfg.lr,
                                          betas=self.cfg.betas)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=self.cfg.alpha_lr,
                                                betas=self.cfg.betas)
        self.baseline = torch.zeros(n_skills, device=self.device)
        self.baseline_count = torch.zeros(n_skills, dtype=torch.long, device=self.device)

    @property
    def alpha(self) -> float:
        """The weight of H(w|z) in J now (0 when the intra-skill term is switched off)."""
        return math.exp(self.log_alpha.item()) if self.cfg.use_intra_skill_diversity else 0.0

    def _baseline_for(self, z: torch.Tensor, score: torch.Tensor) -> torch.Tensor:
        if self.cfg.baseline == "none":
            return torch.zeros_like(score)
        seen = self.baseline_count[z] > 0
        # A skill never seen yet has no baseline: its advantage is 0 rather than a biased guess.
        return torch.where(seen, self.baseline[z], score)

    def _update_baseline(self, z: torch.Tensor, score: torch.Tensor) -> None:
        n = self.baseline.numel()
        counts = torch.bincount(z, minlength=n)
        present = counts > 0
        batch_mean = torch.zeros(n, device=self.device).index_add_(0, z, score)
        batch_mean = batch_mean / counts.clamp(min=1)
        self.baseline_count += present.long()
        rate = torch.maximum(1.0 / self.baseline_count.clamp(min=1).float(),
                             torch.tensor(self.cfg.baseline_rate, device=self.device))
        self.baseline = torch.where(present, self.baseline + rate * (batch_mean - self.baseline),
                                    self.baseline)

    def update(self, z: torch.Tensor, params: Sequence[Mapping[str, Any]], log_q: torch.Tensor,
               discounted_return: torch.Tensor, behaviour_log_prob: torch.Tensor
               ) -> dict[str, float]:
        """One step on theta_g (and alpha) from B episodes.

        z [B] the skills; params the B task parameters w they ran in; log_q [B] log q(z|tau) from
        the current discriminator; discounted_return [B] sum_t gamma^t r_t; behaviour_log_prob [B]
        log g(w|z) when w was drawn. H(w|z) and the alpha loss are averaged over all skills (an
        exact E_z under the uniform prior p(z), since H is analytic; our choice).
        """
        cfg = self.cfg
        z = torch.as_tensor(z, device=self.device).long()
        log_q = torch.as_tensor(log_q, device=self.device).float()
        returns = torch.as_tensor(discounted_return, device=self.device).float()
        behaviour = torch.as_tensor(behaviour_log_prob, device=self.device).float()

        score = generator_score(log_q, returns, cfg.use_inter_skill_diversity,
                                cfg.use_feasibility)
        baseline = self._baseline_for(z, score)
        log_prob = self.generator.log_prob(z, params)
        weight = importance_weight(log_prob, behaviour, cfg.importance_clip)
        entropy = self.generator.entropy(torch.arange(self.generator.n_skills,
                                                      device=self.device))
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
        self._update_baseline(z, score)
        advantage = score - baseline
        metrics.update({
            "entropy": entropy.mean().item(),
            "entropy_min": entropy.min().item(),
            "entropy_max": entropy.max().item(),
            "score": score.mean().item(),
            "advantage_mean": advantage.mean().item(),
            "advantage_std": advantage.std(correction=0).item(),
            "log_prob": log_prob.mean().item(),
            "importance_weight": weight.mean().item(),
        })
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """Everything an update depends on: weights, log alpha, both optimisers, the baselines."""
        return {
            "generator": self.generator.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "optimizer": self.optimizer.state_dict(),
            "alpha_optimizer": self.alpha_optimizer.state_dict(),
            "baseline": self.baseline.clone(),
            "baseline_count": self.baseline_count.clone(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.generator.load_state_dict(state["generator"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
        self.baseline = state["baseline"].clone().to(self.device)
        self.baseline_count = state["baseline_count"].clone().to(self.device)
