"""Trajectory recording: what is written equals what the env emitted, replay restores it exactly,
truncated files recover, Foxglove's schemas decode the scene, frames render, and runs record by
default (and resume without duplicating an episode)."""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import dm_env
import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from slidebench import make_env, methods
from slidebench.bench import record as bench
from slidebench.core import EnvInfo, Episode, EpisodeContext, ObsLayout, Phase, Transition
from slidebench.envs.objects import CATEGORY_RGBA
from slidebench.figures import fig5
from slidebench.loop import run_episode
from slidebench.record import Recorder, RunInfo, Schedule, read_episodes
from slidebench.record.replay import SceneRestorer, main, render_episode, write_frames
from slidebench.run import run


class SkillStub:
    """A skill method without learning: z drawn per pre-training episode from the loop's rng,
    uniform random actions, and in the target stage a random 'high-level choice' per step.
    `crash_after` (class-wide) raises after that many actions, to simulate a killed run."""

    pretrains = True
    n_skills = 4
    crash_after: int | None = None

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any] | None = None, seed: int = 0,
                 device: str = "cpu") -> None:
        self.info, self.rng = info, np.random.default_rng(seed)
        self.z: int | None = None
        self.actions = 0

    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> None:
        self.z = int(rng.integers(self.n_skills)) if phase == "pretrain" else None
        return None

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        self.actions += 1
        if SkillStub.crash_after is not None and self.actions > SkillStub.crash_after:
            raise KeyboardInterrupt("simulated kill")
        if phase == "target":
            self.z = int(self.rng.integers(self.n_skills))
        return self.rng.uniform(self.info.action_low, self.info.action_high).astype(np.float32)

    def current_skill(self) -> int | None:
        return self.z

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        return {}

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state, "actions": self.actions}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.actions = state["actions"]

    def skills_state_dict(self) -> dict[str, Any]:
        return {"n": self.n_skills}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        pass


methods.register("record-stub")(SkillStub)


class Spy:
    """Keeps exactly what the loop handed to observers."""

    def __init__(self) -> None:
        self.episodes: list[dict[str, Any]] = []

    def on_episode_start(self, env, context: EpisodeContext, timestep: dm_env.TimeStep) -> None:
        self.episodes.append({"context": context, "params": dict(env.task.params),
                              "obs": [timestep.observation], "actions": [], "rewards": [],
                              "discounts": [], "skills": []})

    def on_step(self, env, action: np.ndarray, skill: int | None, timestep: dm_env.TimeStep) -> None:
        e = self.episodes[-1]
        e["obs"].append(timestep.observation)
        e["actions"].append(np.array(action))
        e["rewards"].append(timestep.reward)
        e["discounts"].append(timestep.discount)
        e["skills"].append(skill)

    def on_episode_end(self, env) -> None:
        pass


def record(directory: Path, task: str, contexts: list[EpisodeContext], seed: int = 0,
           schedule: Schedule | None = None, skills: list[int] | None = None
           ) -> tuple[Recorder, Spy]:
    """Run one episode per context through the loop's `run_episode` with a recorder and a spy
    (pre-training skills drawn per episode, or the given `skills`)."""
    env = make_env(task, seed=seed)
    layout = ObsLayout.from_observation(env.reset().observation)
    spec = env.action_spec()
    info = EnvInfo(env.task.family, layout, int(spec.shape[0]), spec.minimum, spec.maximum,
                   env.task.space, 20)
    method, spy = SkillStub(info, seed=seed), Spy()
    recorder = Recorder(directory, RunInfo("stub", "PushEnv-A", env.task.family, seed),
                        schedule or Schedule(pretrain_iters=10_000, every=10_000, window=10_000,
                                                 per_skill=100))
    for i, context in enumerate(contexts):
        method.begin_episode(context.phase, np.random.default_rng(context.index))
        if skills is not None:
            method.z = skills[i]
        run_episode(env, method, layout, context, learn=False, observers=[recorder, spy])
    recorder.close()
    return recorder, spy


PRETRAIN = [EpisodeContext("pretrain", 20 * i, False, i) for i in range(3)]
EVAL = [EpisodeContext("target", 40, True, 2) for _ in range(2)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Any]:
    """PushEnv pre-training samples and TidyEnv-A evaluation episodes, recorded once."""
    root = tmp_path_factory.mktemp("rec")
    _, push = record(root / "push", "PushEnv", PRETRAIN)
    _, tidy = record(root / "tidy", "TidyEnv-A", EVAL)
    return {"push": (root / "push", push), "tidy": (root / "tidy", tidy)}


@pytest.mark.parametrize("which", ["push", "tidy"])
def test_recorded_episodes_equal_what_the_env_emitted(recorded, which: str) -> None:
    directory, spy = recorded[which]
    episodes = read_episodes(directory)
    assert len(episodes) == len(spy.episodes)
    for got, sent in zip(episodes, spy.episodes, strict=True):
        c = sent["context"]
        assert (got.phase, got.iteration, got.evaluation, got.index) == \
            (c.phase, c.iteration, c.evaluation, c.index)
        assert got.params == sent["params"]
        for key in sent["obs"][0]:
            assert np.array_equal(got.obs[key], np.stack([o[key] for o in sent["obs"]])), key
        assert np.array_equal(got.actions, np.stack(sent["actions"]).astype(np.float64))
        assert np.array_equal(got.rewards, np.array(sent["rewards"]))
        assert np.array_equal(got.discounts, np.array(sent["discounts"]))
        assert list(got.skills) == sent["skills"]
        assert got.states.shape[0] == got.steps + 1 == len(sent["obs"])
        if c.phase == "pretrain":
            assert got.skill == sent["skills"][0]
    assert all(e.run == "stub/PushEnv-A/seed0" for e in episodes)


def test_filters_select_by_skill_iteration_and_phase(recorded) -> None:
    directory, spy = recorded["push"]
    everything = read_episodes(directory)
    first_skill = everything[0].skill
    assert [e.skill for e in read_episodes(directory, skill=first_skill)] == \
        [e.skill for e in everything if e.skill == first_skill]
    assert [e.iteration for e in read_episodes(directory, iteration=[0, 40])] == [0, 40]
    assert read_episodes(directory, phase="target") == []
    assert len(read_episodes(recorded["tidy"][0], phase="target", evaluation=True)) == 2
    with pytest.raises(TypeError, match="unknown filter"):
        read_episodes(directory, colour="red")


@pytest.mark.parametrize("which", ["push", "tidy"])
def test_restored_states_reproduce_the_recorded_observations(recorded, which: str) -> None:
    episodes = read_episodes(recorded[which][0])
    restorer = SceneRestorer(episodes[0].family)
    for episode in episodes:
        restorer.load(episode.params)
        for t in range(len(episode.states)):
            restorer.set_state(episode.states[t], episode.state_spec)
            observed = restorer.observation()
            for key, value in observed.items():
                np.testing.assert_allclose(value, episode.obs[key][t], rtol=0, atol=1e-12,
                                           err_msg=f"{key} at t={t}")


def _file_offsets(directory: Path) -> tuple[Path, list[int]]:
    """Record 4 episodes into an unclosed file; the file's size after each one."""
    env = make_env("PushEnv-B", seed=1)
    layout = ObsLayout.from_observation(env.reset().observation)
    spec = env.action_spec()
    info = EnvInfo("PushEnv", layout, 3, spec.minimum, spec.maximum, env.task.space, 20)
    recorder = Recorder(directory, RunInfo("stub", "PushEnv-B", "PushEnv", 1),
                        Schedule(0, 0))
    method, sizes = SkillStub(info, seed=1), []
    for _ in range(4):
        run_episode(env, method, layout, EpisodeContext("target", 0, True, 0), learn=False,
                    observers=[recorder])
        sizes.append(recorder._file.tmp.stat().st_size)
    return recorder._file.tmp, sizes


def test_truncated_file_yields_every_complete_episode(tmp_path: Path) -> None:
    tmp, sizes = _file_offsets(tmp_path / "rec")
    assert tmp.name.endswith(".mcap.tmp")      # a killed run leaves this; nothing finished it
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert len(read_episodes(tmp)) == 4
    assert any("ends early" in str(w.message) for w in caught)
    data = tmp.read_bytes()
    cut_file = tmp_path / "cut.mcap"
    # Cut in the middle of each episode (inside its chunk), a few bytes into one, and exactly at
    # each episode boundary.
    middles = [(a + b) // 2 for a, b in zip([0, *sizes[:-1]], sizes, strict=True)]
    for cut in [*middles, *sizes[:-1], sizes[1] + 3, 40]:
        cut_file.write_bytes(data[:cut])
        with pytest.warns(RuntimeWarning):
            got = read_episodes(cut_file)
        assert len(got) == sum(s <= cut for s in sizes), cut
        assert all(e.steps == 20 and len(e.states) == 21 for e in got)


def test_foxglove_channels_decode_with_foxglove_schemas(recorded) -> None:
    directory, spy = recorded["push"]
    path = next(directory.glob("*.mcap"))
    episodes = read_episodes(path)
    scenes, transforms = [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=["/scene", "/tf"], log_time_order=False):
            if channel.topic == "/scene":
                assert schema.name == "foxglove.SceneUpdate"
                scenes.append(SceneUpdate.FromString(message.data))
            else:
                assert schema.name == "foxglove.FrameTransforms"
                transforms.append(FrameTransforms.FromString(message.data))
            assert type(decoded).DESCRIPTOR.full_name == schema.name
    assert len(scenes) == len(episodes)
    assert len(transforms) == sum(e.steps + 1 for e in episodes)
    frames = {tf.child_frame_id for tf in transforms[0].transforms}
    for update in scenes:      # every body-frame entity has a transform, whatever the episode
        assert {e.frame_id for e in update.entities if e.frame_locked} <= frames
    scene, episode = scenes[0], episodes[0]
    entities = {e.id: e for e in scene.entities}
    assert {"world", "sawyer/hand", "object0/body", "can_marker", "box_marker"} <= set(entities)
    # the arm is drawn: its link capsules (hidden behind meshes in renders) are in the scene
    arm = [e for key, e in entities.items() if key.startswith("sawyer/") and e.cylinders]
    assert len(arm) >= 5, sorted(entities)
    assert entities["object0/body"].frame_locked and entities["world"].frame_id == "world"
    marker = entities["can_marker"].cylinders[0]
    assert marker.pose.position.x == pytest.approx(episode.params["can_goal_x"])
    assert marker.pose.position.y == pytest.approx(episode.params["can_goal_y"])
    assert marker.color.r == pytest.approx(CATEGORY_RGBA["can"][0])
    # The object frames follow the recorded object positions step by step.
    for t, message in enumerate(transforms[:episode.steps + 1]):
        poses = {tf.child_frame_id: tf.translation for tf in message.transforms}
        p = poses["object0/body"]
        np.testing.assert_allclose([p.x, p.y, p.z], episode.obs["objects"][t, 0, :3], atol=1e-9)


def _scene_and_frames(path: Path) -> list[tuple[SceneUpdate, set[str]]]:
    """Per episode: its /scene message and the frames its first /tf message poses."""
    out: list[tuple[SceneUpdate, set[str]]] = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/scene", "/tf"],
                                                                log_time_order=False):
            if channel.topic == "/scene":
                out.append((SceneUpdate.FromString(message.data), set()))
            elif not out[-1][1]:
                out[-1][1].update(t.child_frame_id
                                  for t in FrameTransforms.FromString(message.data).transforms)
    return out


def test_an_object_hidden_in_the_first_episode_still_moves_in_later_ones(tmp_path: Path) -> None:
    space = make_env("PushEnv").task.space
    current: dict[str, Any] = {}
    env = make_env("PushEnv", seed=0, params=lambda _rng: current)
    recorder = Recorder(tmp_path, RunInfo("stub", "PushEnv-A", "PushEnv", 0),
                        Schedule(pretrain_iters=100, every=100, window=100, per_skill=10))
    for i, category in enumerate(["none", "box"]):
        current.clear()
        current.update(space.sample(np.random.default_rng(i)), object1_category=category)
        timestep = env.reset()
        recorder.on_episode_start(env, EpisodeContext("pretrain", 20 * i, False, i), timestep)
        while not timestep.last():
            timestep = env.step(np.zeros(3))
            recorder.on_step(env, np.zeros(3), 0, timestep)
        recorder.on_episode_end(env)
    recorder.close()
    (first, first_frames), (second, second_frames) = _scene_and_frames(next(tmp_path.glob("*.mcap")))
    assert "object1/body" not in {e.id for e in first.entities}
    assert "object1/body" in {e.id for e in second.entities} and "object1/body" in second_frames
    for update, frames in ((first, first_frames), (second, second_frames)):
        assert {e.frame_id for e in update.entities if e.frame_locked} <= frames


def test_rendered_frames_are_not_blank_and_move(recorded, tmp_path: Path) -> None:
    episode = read_episodes(recorded["tidy"][0])[0]
    frames = render_episode(episode, [0, episode.steps], height=64, width=80)
    assert frames.shape == (2, 64, 80, 3) and frames.dtype == np.uint8
    for frame in frames:
        assert frame.std() > 10 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    assert np.abs(frames[0].astype(int) - frames[1]).mean() > 0.5     # the arm moved
    from PIL import Image

    strip = write_frames(frames, tmp_path / "strip.png", fps=3)
    assert Image.open(strip).size == (160, 64)
    gif = write_frames(frames, tmp_path / "clip.gif", fps=3)
    assert Image.open(gif).n_frames == 2


def test_replay_command_writes_a_strip(recorded, tmp_path: Path) -> None:
    out = main([str(recorded["push"][0]), "--episode", "1", "--every", "10", "--size", "48x32",
                "--out", str(tmp_path / "s.png")])
    from PIL import Image

    assert Image.open(out).size == (48 * 3, 32)
    with pytest.raises(SystemExit, match="episode"):
        main([str(recorded["push"][0]), "--episode", "99", "--out", str(tmp_path / "x.png")])


def test_replay_to_mp4_when_the_encoder_is_installed(recorded, tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    out = main([str(recorded["push"][0]), "--size", "64x48", "--out", str(tmp_path / "c.mp4")])
    assert out.stat().st_size > 1000


def test_fig5_grid_from_the_last_sample_window(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    early = [EpisodeContext("pretrain", 20 * i, False, i) for i in range(2)]
    late = [EpisodeContext("pretrain", 200 + 20 * i, False, 10 + i) for i in range(5)]
    schedule = Schedule(pretrain_iters=300, every=200, window=100, per_skill=2)
    record(run_dir / "recordings", "PushEnv", early + late, schedule=schedule,
           skills=[0, 0, 2, 1, 2, 1, 3])
    window = fig5.last_window(read_episodes(run_dir))
    assert sorted(e.iteration for e in window) == [200, 220, 240, 260, 280]
    chosen = fig5.choose(window, n_skills=2)
    assert [z for z, _ in chosen] == [1, 2] and all(len(eps) == 2 for _, eps in chosen)
    assert fig5.main([str(run_dir), "--out", str(tmp_path / "paper"), "--skills", "2",
                      "--tile", "40"]) == 0
    from PIL import Image

    image = np.asarray(Image.open(tmp_path / "paper" / "fig5.png").convert("RGB"))
    assert image.shape[1] > 2 * 2 * 40 and image.std() > 20
    with pytest.raises(FileNotFoundError):
        fig5.build([tmp_path / "nothing"], tmp_path / "paper")


def test_evaluation_rounds_can_be_capped(tmp_path: Path) -> None:
    schedule = Schedule(pretrain_iters=0, every=0, eval_episodes=1)
    record(tmp_path, "PushEnv-B", EVAL, schedule=schedule)
    assert [e.index for e in read_episodes(tmp_path)] == [2]


def test_pretraining_windows_end_with_pretraining() -> None:
    s = Schedule(pretrain_iters=500_000, every=50_000, window=4000)
    assert s.window_start(499_980) == 496_000 and s.window_start(496_000) == 496_000
    assert s.window_start(495_999) is None and s.window_start(0) is None
    assert s.window_start(449_990) == 446_000 and s.window_start(46_000) == 46_000
    assert Schedule(pretrain_iters=200, every=50_000).window_start(0) == 0
    assert Schedule(pretrain_iters=200, every=0).window_start(100) is None
    assert Schedule(pretrain_iters=200, every=50_000).window_start(200) is None


def test_record_benchmark_reports_cost_and_overhead() -> None:
    out = bench.run(argparse.Namespace(envs=["PushEnv-B"], episodes=2, method="none"))
    r = out["envs"]["PushEnv-B"]
    assert r["recorded_episodes"] == 2 and r["recorded_steps"] >= 2
    assert r["us_per_recorded_step"] > 0 and 0 < r["overhead"] < 1 and r["bytes_per_step"] > 100
    assert {"smoke", "mini", "paper"} <= set(out["projected"])
    assert out["projected"]["paper"]["recorded_fraction"] < 0.2


# ----- through slidebench.run ---------------------------------------------------------------

TINY = ["budget.pretrain_iters=100", "budget.target_iters=40", "budget.eval_every=20",
        "budget.eval_episodes=2", "budget.checkpoint_every=40", "task=PushEnv-B"]


def _stub_config(run_config, *overrides: str) -> dict:
    cfg = run_config(*overrides)
    cfg["method"] = {"name": "record-stub"}
    return cfg


def _fingerprint(path: Path) -> list[tuple]:
    return [(e.path.name, e.phase, e.iteration, e.index, e.skill, e.obs["objects"].tobytes(),
             e.actions.tobytes()) for e in read_episodes(path)]


@pytest.mark.slow
def test_smoke_run_records_by_default_and_the_switch_turns_it_off(tmp_path: Path,
                                                                  run_config) -> None:
    cfg = _stub_config(run_config, "scale=smoke", f"run_dir={tmp_path / 'on'}")
    assert cfg["record"] is True
    path = run(cfg)
    names = sorted(p.name for p in (path / "recordings").iterdir())
    budget = cfg["budget"]
    rounds = range(0, budget["target_iters"] + 1, budget["eval_every"])
    # One file per evaluation round, named by the iteration it ran at (an episode that ends early
    # on a table collision can move a round past its nominal iteration), and one sample window.
    assert names[-1] == "pretrain-00000000.mcap" and len(names) == len(rounds) + 1
    episodes = read_episodes(path)
    evals = [e for e in episodes if e.evaluation]
    assert len(evals) == len(rounds) * budget["eval_episodes"]
    assert sorted({e.index for e in evals}) == list(range(len(rounds)))
    assert [f"eval-{e.iteration:08d}.mcap" for e in evals] == [e.path.name for e in evals]
    pre = [e for e in episodes if e.phase == "pretrain"]
    counts = np.bincount([e.skill for e in pre])
    assert len(pre) >= 1 and counts.max() <= 2           # at most two samples per skill
    assert json.loads(json.dumps(pre[0].params)) == pre[0].params
    bound = bench.recorded_steps(budget, Schedule(budget["pretrain_iters"],
                                                  cfg["record_pretrain_every"]))
    assert sum(e.steps for e in episodes) <= bound       # the benchmark's projection is an upper bound
    off = run(_stub_config(run_config, "scale=smoke", "record=false", "budget.pretrain_iters=20",
                           "budget.target_iters=20", "budget.eval_every=20",
                           "budget.eval_episodes=1", f"run_dir={tmp_path / 'off'}"))
    assert not (off / "recordings").exists()
    with pytest.raises(ValueError, match="record_pretrain_every"):
        run(_stub_config(run_config, "record_pretrain_every=-1", f"run_dir={tmp_path / 'bad'}"))


def _crash(run_config, run_dir: Path, after: int) -> None:
    """Run TINY with the stub raising at its `after + 1`-th action (a killed process)."""
    SkillStub.crash_after = after
    try:
        with pytest.raises(KeyboardInterrupt):
            run(_stub_config(run_config, *TINY, f"run_dir={run_dir}"))
    finally:
        SkillStub.crash_after = None


def _timeline(run_dir: Path) -> tuple[list[int], list[tuple[int, int]], list[tuple[int, list[int]]]]:
    """Of a finished run, in action order: pre-training episode lengths, target training
    episodes (start iteration, length) and evaluation rounds (iteration, episode lengths)."""
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").open()]
    ends = {phase: [r["iteration"] for r in rows if r["phase"] == phase]
            for phase in ("pretrain", "target")}
    pre = list(np.diff([0, *ends["pretrain"]]))
    starts = [0, *ends["target"][:-1]]
    target = list(zip(starts, np.diff([0, *ends["target"]]), strict=True))
    rounds: dict[int, list[int]] = {}
    for e in read_episodes(run_dir, evaluation=True):
        rounds.setdefault(e.iteration, []).append(e.steps)
    return pre, target, sorted(rounds.items())


@pytest.mark.slow
def test_resumed_run_records_each_episode_once(tmp_path: Path, run_config) -> None:
    whole = run(_stub_config(run_config, *TINY, f"run_dir={tmp_path / 'whole'}"))
    pre, target, rounds = _timeline(whole)
    # Killed in the 4th pre-training episode, after the checkpoint of the 2nd or 3rd: the window's
    # .tmp holds 3 episodes; the resumed run keeps those before its checkpoint, records the rest.
    crashed = tmp_path / "crashed"
    _crash(run_config, crashed, sum(pre[:3]) + pre[3] // 2)
    left = list((crashed / "recordings").iterdir())
    assert [p.name for p in left] == ["pretrain-00000000.mcap.tmp"]
    with pytest.warns(RuntimeWarning):
        assert len(read_episodes(left[0])) == 3      # the episode in flight is lost, no more
    # Had the resumed run been killed while copying those 3 into its new file, the unfinished file
    # it moved aside (.resume) is still there to read, whatever the new .tmp holds.
    left[0].rename(left[0].with_name("pretrain-00000000.mcap.resume"))
    left[0].write_bytes(b"")
    run(_stub_config(run_config, *TINY, f"run_dir={crashed}"))
    assert _fingerprint(crashed) == _fingerprint(whole)
    assert sorted(p.name for p in (crashed / "recordings").iterdir()) == sorted(
        p.name for p in (whole / "recordings").iterdir())
    # Killed in the first target training episode: the last checkpoint is the stage switch, before
    # evaluation round 0, whose file was already finished; the resumed run rewrites that file.
    again = tmp_path / "again"
    _crash(run_config, again, sum(pre) + sum(rounds[0][1]) + target[0][1] // 2)
    assert sorted(p.name for p in (again / "recordings").iterdir()) == \
        ["eval-00000000.mcap", "pretrain-00000000.mcap"]
    first_try = (again / "recordings" / "eval-00000000.mcap").stat().st_mtime_ns
    run(_stub_config(run_config, *TINY, f"run_dir={again}"))
    assert (again / "recordings" / "eval-00000000.mcap").stat().st_mtime_ns > first_try
    assert _fingerprint(again) == _fingerprint(whole)
    # Killed in the middle of evaluation round 1: its .tmp holds the round's first episode; the
    # resumed run (from a checkpoint before the round) records the whole round again.
    mid = tmp_path / "mid"
    iteration, lengths = rounds[1]
    before = sum(pre) + sum(rounds[0][1]) + sum(n for s, n in target if s < iteration)
    _crash(run_config, mid, before + lengths[0] + lengths[1] // 2)
    with pytest.warns(RuntimeWarning):
        assert len(read_episodes(mid / "recordings" / f"eval-{iteration:08d}.mcap.tmp")) == 1
    run(_stub_config(run_config, *TINY, f"run_dir={mid}"))
    assert _fingerprint(mid) == _fingerprint(whole)
    assert not list((mid / "recordings").glob("*.tmp"))


def test_bad_recordings_filters_and_options_are_named_before_any_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from slidebench.record import schema

    junk = tmp_path / "junk.mcap"
    junk.write_text("hello\n")
    with pytest.raises(ValueError, match="junk.mcap: not an MCAP recording"):
        read_episodes(junk)
    (tmp_path / "cut" / "empty.mcap").parent.mkdir()
    (tmp_path / "cut" / "empty.mcap").write_bytes(b"")      # cut at its very start: no episodes
    with pytest.warns(RuntimeWarning):
        assert read_episodes(tmp_path / "cut") == []
    tmp, _ = _file_offsets(tmp_path / "rec")
    with pytest.raises(ValueError, match="phase: got 'pretrian', expected 'pretrain' or 'target'"):
        read_episodes(tmp, phase="pretrian")
    with pytest.warns(RuntimeWarning):
        episodes = read_episodes(tmp)
    assert episodes and all(e.skill is None for e in episodes)   # target stage: no single z
    monkeypatch.setattr(schema, "FORMAT_VERSION", "99")
    other, _ = _file_offsets(tmp_path / "v99")
    monkeypatch.undo()
    with pytest.raises(ValueError, match="recording format version '99'; this checkout reads "
                                         "version '1'"):
        read_episodes(other)
    # the replay command checks its options before reading or rendering anything
    with pytest.raises(SystemExit, match="--out: unknown format '.avi'"):
        main([str(tmp_path / "does-not-exist"), "--out", "x.avi"])
    for bad in (["--size", "320"], ["--camera", "foo"], ["--every", "0"]):
        with pytest.raises(SystemExit) as exit_:
            main([str(tmp), "--out", str(tmp_path / "x.png"), *bad])
        assert exit_.value.code == 2, bad
    assert "--size: got '320', expected WIDTHxHEIGHT" in capsys.readouterr().err
