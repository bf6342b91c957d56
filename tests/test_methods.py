"""The method contract, over every registered method, and the baselines' intrinsic rewards.

Every method module of `slidebench.methods` (so a new one is covered without editing this file)
runs its pre-training (if any) and target stage at a tiny budget on one target of each family,
repeats exactly with the same seed, and resumes exactly from checkpoints taken in each stage
(state_dict -> torch.save -> a fresh instance -> load_state_dict -> continue), acts within the
env's bounds and rejects an unknown `method.*` key before compute. What goes beyond that, the
metrics it reports and whether its actions span the range, is checked as its `contract` declares
(slidebench/methods/schema.py). The tiny budget is built from the method's own composed config:
budget.* and method.stage.* for everyone, plus n_skills / episode_buffer / every section's
batch_size where the method has those keys.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import torch

import slidebench.loop as loop_module
from slidebench import methods
from slidebench.core import ObsLayout, Transition
from slidebench.learners.buffer import ReplayBuffer
from slidebench.methods.dads import (
    DadsReward,
    RunningMoments,
    SkillDynamics,
    SkillDynamicsConfig,
    dads_reward,
    delta_weights,
    gaussian_log_prob,
    state_delta,
)
from slidebench.methods.diayn import DiaynReward, StateDiscriminatorConfig, diayn_reward
from slidebench.methods.offpolicy import OffPolicyTrainer
from slidebench.methods.schema import (
    Contract,
    MethodConfig,
    StageConfig,
    config_of,
    configure,
    contract_of,
)
from slidebench.methods.slide import Slide
from slidebench.methods.uniform import Uniform
from slidebench.run import run

CONF = Path(methods.__file__).resolve().parents[1] / "conf" / "method"
# the package's own methods; not the stubs other test modules register
METHODS = sorted(name for name, cls in methods.methods().items()
                 if cls.__module__.startswith(f"{methods.__name__}."))
BUDGET = ["budget.pretrain_iters=40", "budget.target_iters=40", "budget.eval_every=20",
          "budget.eval_episodes=1", "budget.checkpoint_every=20", "method.stage.warmup=10",
          "record=false"]
_TINY: dict[str, list[str]] = {}


def tiny(run_config, method: str) -> list[str]:
    """Overrides for a seconds-long run of `method`, from the keys its config actually has."""
    if method not in _TINY:
        cfg = run_config(f"method={method}")["method"]
        extra = [f"method={method}"]
        if "n_skills" in cfg:
            extra.append("method.n_skills=4")
        if "episode_buffer" in cfg:
            extra.append("method.episode_buffer=16")
        extra += [f"method.{key}.batch_size=16" for key, section in cfg.items()
                  if isinstance(section, dict) and "batch_size" in section]
        _TINY[method] = BUDGET + extra
    return _TINY[method]


def phases(path: Path) -> set[str]:
    return {json.loads(line)["phase"] for line in (path / "metrics.jsonl").open()}


def test_every_method_has_a_config(run_config) -> None:
    """A yaml per method whose keys its config dataclass accepts, and declarations of the right
    types (`pretrains`; `config` and `contract` where declared)."""
    assert {"slide", "sac", "hrl", "diayn", "dads", "uniform"} <= set(METHODS)
    for name in METHODS:
        assert (CONF / f"{name}.yaml").is_file(), f"method {name!r} has no conf/method/{name}.yaml"
        cls = methods.get(name)
        assert isinstance(cls.pretrains, bool)
        assert isinstance(contract_of(cls), Contract)
        built = configure(config_of(cls), run_config(f"method={name}")["method"])
        assert isinstance(built, MethodConfig)


class Crash(Exception):
    """A simulated kill of the process at the start of an episode."""


def check_run(path: Path, method: str) -> None:
    """The run directory of a finished tiny run: evaluations, finite metrics (those the method's
    contract promises among them), its stages."""
    pretrains, contract = methods.get(method).pretrains, contract_of(methods.get(method))
    evals = pd.read_csv(path / "eval.csv")
    assert list(evals.iteration) == [0, 20, 40]
    assert np.isfinite(evals.average_return).all() and np.isfinite(evals.std_return).all()
    rows = [json.loads(line) for line in (path / "metrics.jsonl").open()]
    values = [v for row in rows for k, v in row.items() if k not in ("phase", "iteration")]
    assert values and np.isfinite(values).all(), "non-finite training metrics"
    for prefix in contract.metrics:
        assert any(k.startswith(prefix) for row in rows for k in row), f"no {prefix}* metrics"
    assert phases(path) == ({"pretrain", "target"} if pretrains else {"target"})
    assert (path / "skills.pt").is_file() == pretrains


def same_files(a: Path, b: Path, what: str) -> None:
    for name in ("eval.csv", "metrics.jsonl"):
        assert (a / name).read_text() == (b / name).read_text(), f"{what}: {name} differs"


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_method_contract(tmp_path: Path, run_config, method: str,
                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Both families, same seed -> same files, and exact resumption from each stage."""
    pretrains = methods.get(method).pretrains
    push = run_config("task=PushEnv-B", *tiny(run_config, method))
    tidy = run_config("task=TidyEnv-B", *tiny(run_config, method))
    first = run({**copy.deepcopy(push), "run_dir": str(tmp_path / "push")})
    check_run(first, method)
    again = run({**copy.deepcopy(push), "run_dir": str(tmp_path / "push-again")})
    same_files(first, again, "same seed")
    full = run({**copy.deepcopy(tidy), "run_dir": str(tmp_path / "tidy")})
    check_run(full, method)

    # Kill the process once per stage, one checkpoint in; each restart builds a fresh method and
    # loads the checkpoint's state_dict, and the finished run must equal the uninterrupted one.
    real, crashed = loop_module.run_episode, set()

    def crashing(env, method_, layout, context, learn, observers=()):  # type: ignore[no-untyped-def]
        if learn and context.iteration >= 20 and context.phase not in crashed:
            crashed.add(context.phase)
            raise Crash(context.phase)
        return real(env, method_, layout, context, learn, observers)

    monkeypatch.setattr(loop_module, "run_episode", crashing)
    for _ in range(3):
        try:
            resumed = run({**copy.deepcopy(tidy), "run_dir": str(tmp_path / "resumed")})
            break
        except Crash:
            continue
    assert crashed == ({"pretrain", "target"} if pretrains else {"target"})
    same_files(full, resumed, "resumed")
    if pretrains:   # the pre-training artifact loads into a fresh instance
        skills = torch.load(full / "skills.pt", weights_only=False)
        probe = loop_module.Loop(lambda info: methods.get(method)(info, tidy["method"], 1),
                                 "TidyEnv-B", 1, loop_module.Budget(0, 1, 1, 1, 1))
        probe.method.load_skills(skills)
        _assert_same(probe.method.skills_state_dict(), skills)


def _assert_same(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b)
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b)
    elif isinstance(a, list | tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    else:
        assert a == b


@pytest.mark.parametrize("method", METHODS)
def test_unknown_method_key_fails_before_compute(tmp_path: Path, run_config, method: str) -> None:
    with pytest.raises(ValueError, match="not_a_key"):
        run(run_config(f"method={method}", "+method.not_a_key=1", f"run_dir={tmp_path}"))
    assert not (tmp_path / "eval.csv").exists()


@pytest.mark.parametrize("method, override, message", [
    ("sac", "method.stage.finetune_skills=false", "finetune_skills"),
    ("hrl", "method.stage.finetune_skills=false", "finetune_skills"),
    ("diayn", "method.n_skills=0", "method.n_skills"),
    ("dads", "method.dynamics.lr=fast", "method.dynamics.lr"),
    ("uniform", "+method.generator=learned", "method.generator"),
])
def test_method_specific_bad_values(tmp_path: Path, run_config, method: str, override: str,
                                    message: str) -> None:
    with pytest.raises(ValueError, match=message):
        run(run_config(f"method={method}", override, f"run_dir={tmp_path}"))


def test_uniform_is_slide_with_the_uniform_generator(run_config) -> None:
    assert issubclass(Uniform, Slide)
    cfg = run_config("method=uniform", "method.n_skills=4")["method"]
    loop = loop_module.Loop(lambda info: Uniform(info, cfg, 0), "PushEnv-B", 0,
                            loop_module.Budget(0, 1, 1, 1, 1))
    method = loop.method
    assert method.cfg.generator == "uniform"
    rng = np.random.default_rng(0)
    assert method.begin_episode("pretrain", rng) is None     # None: w ~ Uniform(W) by the loop
    assert 0 <= method.current_skill() < 4


def test_methods_without_pretraining_refuse_an_artifact(run_config) -> None:
    for name in ("sac", "hrl"):
        cfg = run_config(f"method={name}")["method"]
        loop = loop_module.Loop(lambda info, n=name, c=cfg: methods.get(n)(info, c, 0),
                                "PushEnv-B", 0, loop_module.Budget(0, 1, 1, 1, 1))
        assert loop.method.skills_state_dict() == {}
        loop.method.load_skills({})
        with pytest.raises(ValueError, match="does not pre-train"):
            loop.method.load_skills({"skills": {}})


# ----- DIAYN: r = log q(z|s') - log p(z) ---------------------------------------------------------

LAYOUT = ObsLayout(gripper_dim=3, n_slots=2, object_dim=2)


def _obs(gripper: list[list[float]], mask: tuple[float, float] = (1.0, 0.0)) -> torch.Tensor:
    """Flat observations with the given gripper positions and one object at (0.1, 0.2)."""
    rows = [LAYOUT.flatten({"gripper": np.asarray(g), "objects": np.array([[0.1, 0.2], [0, 0]]),
                            "object_mask": np.asarray(mask)}) for g in gripper]
    return torch.as_tensor(np.stack(rows))


def test_diayn_reward_is_the_log_ratio() -> None:
    logits = torch.tensor([[4.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 4.0, 0.0, 0.0]])
    z = torch.tensor([0, 0, 0])
    r = diayn_reward(logits, z)
    expected = logits.log_softmax(-1)[:, 0] + math.log(4)
    torch.testing.assert_close(r, expected)
    assert r[0] > 0 and r[0] < math.log(4)       # attributed to z: positive, below log K
    assert abs(float(r[1])) < 1e-6               # q uniform: no information
    assert r[2] < 0                              # attributed to another skill


def test_diayn_reward_is_higher_where_the_discriminator_sees_the_skill() -> None:
    learner = DiaynReward(LAYOUT, 2, StateDiscriminatorConfig(lr=3e-3), seed=0)
    near, far = [0.2, 0.0, 0.1], [-0.2, 0.0, 0.1]
    s = _obs([near, far] * 16)
    z = torch.tensor([0, 1] * 16)
    batch = {"obs": s, "next_obs": s, "skill": z, "action": torch.zeros(32, 3)}
    before = diayn_reward(learner.logits(s), z)
    reward, metrics = learner.relabel(batch)
    torch.testing.assert_close(reward, before)   # scored with q before its own step
    for _ in range(60):
        learner.relabel(batch)
    probe = _obs([near, far])
    r0 = diayn_reward(learner.logits(probe), torch.tensor([0, 0]))
    r1 = diayn_reward(learner.logits(probe), torch.tensor([1, 1]))
    assert r0[0] > r0[1] and r1[1] > r1[0]       # s' of skill z -> higher reward under z
    assert r0[0] > 0 and metrics.keys() >= {"diayn/loss", "diayn/accuracy", "diayn/reward"}


# ----- DADS: r = log q(s'|s,z) - log((1/K) sum_i q(s'|s,z_i)) -------------------------------------

def test_dads_reward_is_positive_when_z_predicts_best() -> None:
    log_q = torch.tensor([[-1.0, -5.0, -5.0], [-5.0, -1.0, -5.0], [-2.0, -2.0, -2.0]])
    z = torch.tensor([0, 0, 1])
    r = dads_reward(log_q, z)
    expected = log_q[torch.arange(3), z] - torch.log(log_q.exp().mean(-1))
    torch.testing.assert_close(r, expected)
    assert r[0] > 0 and r[0] <= math.log(3)      # z predicts s' best
    assert r[1] < 0                              # another skill predicts s' better
    assert abs(float(r[2])) < 1e-6               # every skill predicts the same


def test_dads_likelihood_pieces() -> None:
    x, mean = torch.randn(5, 4), torch.randn(5, 4)
    weight = torch.tensor([1.0, 1.0, 0.0, 1.0]).expand(5, 4)
    normal = torch.distributions.Normal(mean, 1.0).log_prob(x)
    torch.testing.assert_close(gaussian_log_prob(x, mean, weight), (normal * weight).sum(-1))
    s = _obs([[0.0, 0.0, 0.1]])
    assert delta_weights(LAYOUT, s).tolist() == [[1, 1, 1, 1, 1, 0, 0]]
    assert state_delta(LAYOUT, s, s + 1).shape == (1, 7)
    net = SkillDynamics(LAYOUT, 3, 16)
    obs = _obs([[0.0, 0.1, 0.2], [0.3, 0.0, 0.1]])
    every = net.all_skills(net.encoder(obs))
    for k in range(3):
        torch.testing.assert_close(every[:, k], net(obs, torch.tensor([k, k])))
    moments = RunningMoments(2, 0.9, torch.device("cpu"))
    moments.update(torch.tensor([[1.0, 5.0], [3.0, 7.0]]), torch.tensor([[1.0, 0.0], [1.0, 0.0]]))
    assert moments.mean.tolist() == [2.0, 0.0] and moments.var.tolist() == [1.0, 1.0]
    moments.update(torch.tensor([[4.0, 1.0]]), torch.tensor([[1.0, 1.0]]))
    torch.testing.assert_close(moments.mean, torch.tensor([2.2, 1.0]))


def test_dads_reward_is_positive_for_the_skill_whose_dynamics_fit() -> None:
    learner = DadsReward(LAYOUT, 2, SkillDynamicsConfig(lr=3e-3), seed=0)
    rng = np.random.default_rng(0)
    start = rng.uniform(-0.3, 0.3, (64, 3)).tolist()
    s = _obs(start)
    step = torch.zeros_like(s)
    z = torch.tensor([0, 1] * 32)
    step[:, 0] = torch.where(z == 0, 0.01, -0.01)  # skill 0 moves the gripper +x, skill 1 -x
    batch = {"obs": s, "next_obs": s + step, "skill": z, "action": torch.zeros(64, 3)}
    for _ in range(150):
        reward, metrics = learner.relabel(batch)
    log_q = learner.log_probs(s, s + step)
    r_own = dads_reward(log_q, z)
    r_other = dads_reward(log_q, 1 - z)
    assert (r_own > 0).all() and (r_other < 0).all()
    assert float(r_own.max()) <= math.log(2) + 1e-6
    assert metrics.keys() >= {"dads/loss", "dads/reward"} and metrics["dads/reward"] > 0


@pytest.mark.parametrize("method", METHODS)
def test_actions_stay_within_the_envs_bounds(run_config, method: str) -> None:
    """TidyEnv's finger command lies in [0, 1] where the arm's lie in [-1, 1]: every method acts
    within the env's own bounds, and one whose contract says `spans_actions` uses both halves of
    every dimension's range, the finger's included (unmapped [-1, 1] actions would send "fully
    open" for all of its lower half)."""
    # uniform warmup actions would span the range whatever the policy's mapping: policy only
    cfg = run_config("task=TidyEnv-B", *tiny(run_config, method), "++method.stage.uniform_warmup=false")
    actions: list[np.ndarray] = []

    class Watch:
        def on_episode_start(self, *_args: Any) -> None: ...

        def on_step(self, _env: Any, action: np.ndarray, *_args: Any) -> None:
            actions.append(np.asarray(action))

        def on_episode_end(self, *_args: Any) -> None: ...

    loop = loop_module.Loop(lambda info: methods.get(method)(info, cfg["method"], 0), "TidyEnv-B", 0,
                            loop_module.Budget(40, 40, 20, 1, 10**9), observers=[Watch()])
    loop.run()
    spec = loop.target_env.action_spec()
    taken = np.stack(actions)
    assert (taken >= spec.minimum).all() and (taken <= spec.maximum).all()
    if contract_of(methods.get(method)).spans_actions:
        middle = (spec.minimum + spec.maximum) / 2
        assert (taken < middle).any(axis=0).all() and (taken > middle).any(axis=0).all()


@pytest.mark.parametrize("method", ["sac", "slide"])
@pytest.mark.parametrize("uniform", [True, False])
def test_sac_from_scratch_acts_uniformly_during_its_warmup(run_config, method: str,
                                                           uniform: bool) -> None:
    """A SAC learner trained from scratch (the baseline's target stage, a pre-training's skills)
    explores with uniform random actions until its warmup ends, as SAC's reference
    implementations do; a fresh policy's own actions stay near the workspace's centre. The
    hierarchy's target stage always acts through its skills, and evaluation is greedy."""
    cfg = run_config(*tiny(run_config, method), "method.stage.warmup=1000000",
                     f"method.stage.uniform_warmup={str(uniform).lower()}")
    taken: dict[tuple[str, bool], list[np.ndarray]] = {}

    class Watch:
        def on_episode_start(self, _env: Any, context: Any, _ts: Any) -> None:
            self.key = (context.phase, context.evaluation)

        def on_step(self, _env: Any, action: np.ndarray, *_args: Any) -> None:
            taken.setdefault(self.key, []).append(np.asarray(action))

        def on_episode_end(self, *_args: Any) -> None: ...

    loop = loop_module.Loop(lambda info: methods.get(method)(info, cfg["method"], 0), "PushEnv-B",
                            0, loop_module.Budget(200, 200, 100, 2, 10**9), observers=[Watch()])
    loop.run()
    scratch = "target" if method == "sac" else "pretrain"
    spread = {key: np.stack(a).std(axis=0).min() for key, a in taken.items()}
    # uniform over [-1, 1]: std 0.577 per dimension; a fresh policy's: ~0.2
    assert (spread[(scratch, False)] > 0.45) == uniform
    assert all(v < 0.45 for (phase, evaluation), v in spread.items()
               if evaluation or phase != scratch)


# ----- SLIDE: the generator is scored on episodes q has not trained on --------------------------


def _slide(run_config, *overrides: str) -> Slide:
    cfg = run_config("method=slide", "method.n_skills=4", *overrides)["method"]
    loop = loop_module.Loop(lambda info: Slide(info, cfg, 0), "PushEnv-B", 0,
                            loop_module.Budget(0, 1, 1, 1, 1))
    return loop.method


def _feed(method: Slide, episodes: int, tau_tells_z: bool, seed: int = 0) -> list[dict]:
    """Synthetic pre-training episodes: observations random, or the gripper set by the skill."""
    rng = np.random.default_rng(seed)
    layout, horizon = method.info.layout, method.info.horizon
    history = []
    for _ in range(episodes):
        params = method.begin_episode("pretrain", rng)(rng)
        gripper = rng.standard_normal((horizon + 1, layout.gripper_dim))
        if tau_tells_z:
            gripper[:] = method.z
        objects = rng.standard_normal((horizon + 1, layout.n_slots, layout.object_dim))
        obs = np.stack([layout.flatten({"gripper": g, "objects": o,
                                        "object_mask": np.ones(layout.n_slots)})
                        for g, o in zip(gripper, objects, strict=True)]).astype(np.float32)
        episode = loop_module.Episode(obs, rng.uniform(-1, 1, (horizon, method.info.act_dim)),
                                      np.zeros(horizon, np.float32), params, terminated=False)
        history.append(method.end_episode(episode, "pretrain"))
    return history


@pytest.mark.slow
def test_slide_scores_each_episode_before_the_discriminator_trains_on_it(run_config) -> None:
    """The verdict the generator learns from is q's log q(z|tau) from before q's step that
    includes the episode, and held-out accuracy stays near chance when tau says nothing of z
    (scoring replayed episodes read up to 5x chance at K = 64: memorisation)."""
    method = _slide(run_config, "method.generator_window=64", "method.discriminator.lr=3e-3",
                    "method.generator_learner.batch_size=32")
    before = copy.deepcopy(method.discriminator)
    history = _feed(method, 1, tau_tells_z=False)
    slot = int(method.episodes.recent(1)[0])
    episode = method.episodes.batch(np.array([slot]))
    expected = before.log_prob(episode.trajectories, episode.z)
    assert float(episode.log_q[0]) == pytest.approx(float(expected[0]), abs=1e-6)
    assert float(method.discriminator.log_prob(episode.trajectories, episode.z)[0]) != \
        pytest.approx(float(expected[0]), abs=1e-6)          # q has moved since
    history += _feed(method, 299, tau_tells_z=False, seed=1)
    accuracy = [m["discriminator/heldout_accuracy"] for m in history[100:]]
    assert max(accuracy) < 2 * 0.25
    assert all(m["generator/entropy_uniform"] > 12.0 for m in history)


def test_slide_heldout_accuracy_rises_when_tau_tells_z(run_config) -> None:
    method = _slide(run_config, "method.generator_window=64", "method.discriminator.lr=3e-3",
                    "method.generator_learner.batch_size=32")
    history = _feed(method, 300, tau_tells_z=True)
    assert history[-1]["discriminator/heldout_accuracy"] > 0.9
    assert history[-1]["discriminator/heldout_log_q"] > math.log(0.5)


@pytest.mark.parametrize("time_limit", ["bootstrap", "terminal"])
def test_the_time_limit_bootstraps_unless_the_stage_makes_it_terminal(time_limit: str) -> None:
    """A collision always ends the learners' targets; the 20-step time limit only where
    `method.stage.time_limit` is "terminal" (the replay stores discount 0 for an end)."""
    replay = ReplayBuffer(8, 2, 1)
    trainer = OffPolicyTrainer(None, replay, StageConfig(warmup=10**9, time_limit=time_limit),
                               np.random.default_rng(0), "x/")
    obs, action = np.zeros(2, np.float32), np.zeros(1, np.float32)
    for terminated, truncated in ((False, False), (False, True), (True, False)):
        trainer.observe(Transition(obs, action, 0.0, obs, terminated, truncated), None)
    discounts = replay.sample(4000, np.random.default_rng(0))["discount"]
    assert sorted(set(discounts.tolist())) == [0.0, 1.0]
    ends = 1 if time_limit == "bootstrap" else 2          # of the three stored transitions
    assert float(1 - discounts.mean()) == pytest.approx(ends / 3, abs=0.05)
    assert trainer.ends(Transition(obs, action, 0.0, obs, False, True)) == (
        time_limit == "terminal")


def test_the_loop_marks_each_episodes_last_step_as_the_time_limit(run_config) -> None:
    """With `method.stage.time_limit=terminal` a SAC run's replay ends exactly one transition of
    every 20-step episode (PushEnv-B under uniform warmup actions never hits the table)."""
    cfg = run_config(*tiny(run_config, "sac"), "method.stage.warmup=1000000",
                     "method.stage.time_limit=terminal")
    loop = loop_module.Loop(lambda info: methods.get("sac")(info, cfg["method"], 0), "PushEnv-B",
                            0, loop_module.Budget(0, 200, 100, 1, 10**9))
    loop.run()
    replay = loop.method.trainer.replay
    discounts = replay.sample(20_000, np.random.default_rng(0))["discount"]
    assert len(replay) == 200
    assert float(1 - discounts.mean()) == pytest.approx(1 / 20, abs=0.01)
