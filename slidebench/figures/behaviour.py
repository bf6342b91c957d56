"""What a target run's greedy policy does, read from the recording of one evaluation round.

An evaluation return of exactly 0 on PushEnv can mean a policy that pushes as much towards the
goals as away from them, or one that never touches an object; only the latter says the skills give
the hierarchy nothing to work with. So, per round: the share of episodes in which any object moved,
how low the fingertip went (the objects stand on the table, their centres 1.5-3 cm above it), and
for a hierarchy how many skills pi_h chose and how often its favourite. The paper-budget spot check
keeps each complete target run's last round (REPORT.md, "Paper-budget spot check").
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slidebench.record.reader import RecordedEpisode, read_episodes

MOVED = 0.001
"""An object moved in an episode when its centre ends more than this (m) from where it started in
the table plane (our choice: a resting object's recorded drift over an episode is exactly 0)."""


@dataclass(frozen=True)
class Behaviour:
    """One evaluation round's episodes, summarised."""

    iteration: int
    episodes: int
    mean_return: float
    moved_share: float              # episodes in which some object moved more than MOVED
    lowest_tip: float               # m: median over episodes of the fingertip's lowest height
    object_height: float            # m: median over episodes of the highest object centre
    skills_used: int | None         # distinct skills pi_h chose (None: no skills)
    top_skill_share: float | None   # share of the round's steps on its most chosen skill


def summarise(episodes: Sequence[RecordedEpisode]) -> Behaviour:
    """The Behaviour of one round's episodes (all from one evaluation round)."""
    if not episodes:
        raise ValueError("no episodes to summarise")
    moved, lowest, heights = [], [], []
    for e in episodes:
        present = e.obs["object_mask"][0] > 0
        xy = e.obs["objects"][:, present, :2]
        moved.append(bool((np.linalg.norm(xy[-1] - xy[0], axis=-1) > MOVED).any()))
        lowest.append(float(e.obs["gripper"][:, 2].min()))
        heights.append(float(e.obs["objects"][0, present, 2].max()))
    chosen = Counter(int(z) for e in episodes for z in e.skills if z >= 0)
    steps = sum(chosen.values())
    return Behaviour(iteration=episodes[0].iteration, episodes=len(episodes),
                     mean_return=float(np.mean([e.episode_return for e in episodes])),
                     moved_share=float(np.mean(moved)), lowest_tip=float(np.median(lowest)),
                     object_height=float(np.median(heights)),
                     skills_used=len(chosen) if steps else None,
                     top_skill_share=max(chosen.values()) / steps if steps else None)


def last_round(run_dir: Path) -> Path | None:
    """The recording of a run's last evaluation round (None without one)."""
    found = sorted((run_dir / "recordings").glob("eval-*.mcap"))
    return found[-1] if found else None


def of_run(run_dir: Path) -> Behaviour | None:
    """The Behaviour of a run's last recorded evaluation round (None without a recording)."""
    path = last_round(run_dir)
    return None if path is None else summarise(read_episodes(path, evaluation=True))
