"""Fig. 5 of the paper: example generated tasks and learned skills, from a run's MCAP recordings.

`python -m slidebench.figures fig5 RUN_DIR [RUN_DIR ...] [--out DIR] [--skills 4]` (DIR: the first
RUN_DIR unless given, so the committed paper/fig5.png is replaced only when asked)

Paper (Fig. 5 caption): "two sampled trajectories associated with the same skill index in each
grey block. Each column shows the initialization of the generated task (the top tile) and the
execution of the skill (the second and the third tiles). Different colors indicate destinations
of different object categories including cans (red), boxes (green), and dishware (blue)."

Per run directory (one row; pass a PushEnv and a TidyEnv run for both domains), the episodes come
from the run's last pre-training sample window (the finished skills; see slidebench/record/
writer.py for the schedule). `--skills` skills are shown: among those with two recorded episodes
in that window, the ones with the highest mean return (ties: lower z first), drawn in order of z.
Tiles are re-rendered from the recorded physics states at t = 0, T // 2 and T; the destination
markers are the environment's own per-category discs (TidyEnv: a disc on top of the rack, or at
the foot of the rack for "under"). Output: paper/fig5.png.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from slidebench.config import positive_int
from slidebench.envs.objects import CATEGORY_RGBA
from slidebench.figures import PROG
from slidebench.record import RecordedEpisode, read_episodes
from slidebench.record.replay import CAMERAS, SceneRestorer, render_episode

NAME = "fig5"
BLOCK_GREY = "0.85"
PER_SKILL = 2                  # trajectories per skill (the paper's two columns per block)


def last_window(episodes: Sequence[RecordedEpisode]) -> list[RecordedEpisode]:
    """The pre-training episodes of the latest recording file (the last sample window)."""
    pretrain = [e for e in episodes if e.phase == "pretrain"]
    if not pretrain:
        return []
    latest = max(pretrain, key=lambda e: (e.metadata.get("iteration", "0").zfill(12), e.path.name))
    return [e for e in pretrain if e.path == latest.path]


def choose(episodes: Sequence[RecordedEpisode], n_skills: int
           ) -> list[tuple[int, list[RecordedEpisode]]]:
    """(z, its first two episodes) for up to `n_skills` skills: those with two episodes and the
    highest mean return, in order of z. Skills with one episode fill in when too few have two."""
    by_skill: dict[int, list[RecordedEpisode]] = defaultdict(list)
    for e in episodes:
        if e.skill is not None:
            by_skill[e.skill].append(e)
    ranked = sorted(by_skill.items(), key=lambda item: (
        -min(len(item[1]), PER_SKILL),
        -float(np.mean([e.episode_return for e in item[1][:PER_SKILL]])), item[0]))
    chosen = ranked[:n_skills]
    return sorted(((z, eps[:PER_SKILL]) for z, eps in chosen), key=lambda item: item[0])


def tiles(episode: RecordedEpisode, restorer: SceneRestorer, size: int,
          camera: str) -> np.ndarray:
    """The three tiles of one column: the generated task at t = 0, then T // 2 and T."""
    steps = [0, episode.steps // 2, episode.steps]
    return render_episode(episode, steps, height=size, width=size, camera=camera,
                          restorer=restorer)


def draw(rows: Sequence[tuple[str, list[tuple[int, list[RecordedEpisode]]]]], out: Path,
         tile: int = 160, camera: str = "overview") -> Path:
    """Lay out one row of grey blocks per run (a block per skill, a column per trajectory, three
    tiles per column) and write out/fig5.png."""
    gap, pad, title, legend = 6, 8, 22, 34          # pixels
    block_w = PER_SKILL * tile + (PER_SKILL - 1) * gap + 2 * pad
    block_h = 3 * tile + 2 * gap + 2 * pad + title
    width = max(len(skills) for _, skills in rows) * (block_w + gap) + gap
    height = len(rows) * (block_h + gap) + gap + legend
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    restorers: dict[str, SceneRestorer] = {}

    def box(x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        """Figure coordinates of a box given in pixels from the top-left corner."""
        return (x / width, 1 - (y + h) / height, w / width, h / height)

    for r, (label, skills) in enumerate(rows):
        top = gap + r * (block_h + gap)
        for b, (z, episodes) in enumerate(skills):
            left = gap + b * (block_w + gap)
            fig.patches.append(Rectangle((left / width, 1 - (top + block_h) / height),
                                         block_w / width, block_h / height, color=BLOCK_GREY,
                                         transform=fig.transFigure, zorder=-10))
            fig.text((left + block_w / 2) / width, 1 - (top + pad + title / 2) / height,
                     f"{label}   z = {z}", ha="center", va="center", fontsize=10)
            for c, episode in enumerate(episodes):
                restorer = restorers.setdefault(episode.family, SceneRestorer(episode.family))
                for k, frame in enumerate(tiles(episode, restorer, tile, camera)):
                    x = left + pad + c * (tile + gap)
                    y = top + pad + title + k * (tile + gap)
                    ax = fig.add_axes(box(x, y, tile, tile))
                    ax.imshow(frame)
                    ax.set_axis_off()
    handles = [Patch(color=CATEGORY_RGBA[c][:3], label=name)
               for c, name in (("can", "cans"), ("box", "boxes"), ("dish", "dishware"))]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False, fontsize=9,
               title="destinations", title_fontsize=9, bbox_to_anchor=(0.5, 0.0))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{NAME}.png"
    fig.savefig(path, dpi=dpi)
    return path


def build(run_dirs: Sequence[str | Path], out: str | Path, n_skills: int = 4,
          tile: int = 160, camera: str = "overview") -> Path:
    """Fig. 5 from the recordings of one or more run directories (one row each)."""
    rows = []
    for run_dir in run_dirs:
        window = last_window(read_episodes(run_dir, phase="pretrain"))
        chosen = choose(window, n_skills)
        if not chosen:
            raise FileNotFoundError(f"{run_dir}: no recorded pre-training episodes with a skill "
                                    "(a method without pre-training, or record=false)")
        rows.append((window[0].family, chosen))
    return draw(rows, Path(out), tile=tile, camera=camera)


def main(argv: list[str] | None = None) -> int:
    """The `fig5` command of `python -m slidebench.figures`."""
    import argparse

    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}",
                                description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path, help="run directories (one row each)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: the first RUN_DIR; --out paper for the committed figure)")
    p.add_argument("--skills", type=positive_int, default=4, help="skills (grey blocks) per run")
    p.add_argument("--tile", type=positive_int, default=160, help="tile size in pixels")
    p.add_argument("--camera", default="overview", choices=CAMERAS)
    args = p.parse_args(argv)
    path = build(args.run_dirs, args.out or args.run_dirs[0], args.skills, args.tile, args.camera)
    print(f"wrote {path}")
    return 0
