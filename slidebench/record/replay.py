"""Re-rendering recorded episodes from their physics states, offscreen, and the replay command.

`python -m slidebench.replay PATH.mcap --episode N --out clip.mp4` (or .gif, or .png for
a strip of frames). The scene is rebuilt, not replayed from pixels: an environment of the
episode's family is reset with the recorded task parameters w (which reshapes the objects and
places the goals and racks exactly as in the recorded episode), then each step's recorded state
is restored with `mj_setState` and `mj_forward`, and the frame is rendered with MUJOCO_GL=egl
(set by `import slidebench`) without shadows (the arena turns them off). Restoring the state
reproduces the recorded observations exactly, which tests/test_record.py checks.

Video: `.mp4` needs the optional `imageio-ffmpeg` package (`pip install -e .[video]`; its wheel
carries its own ffmpeg binary); `.gif` and `.png` only need pillow.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from slidebench.config import positive_int
from slidebench.envs.registry import make_env
from slidebench.envs.tabletop import TabletopEnvironment
from slidebench.record.reader import RecordedEpisode, read_episodes


class SceneRestorer:
    """An environment of one family whose state can be set to any recorded step.

    One environment serves many episodes: its task parameters come from `load(params)`, applied
    at the reset that `load` performs.
    """

    def __init__(self, family: str) -> None:
        self.family = family
        self._params: dict[str, Any] = {}
        self.env: TabletopEnvironment = make_env(family, params=lambda _rng: self._params)
        self._loaded: dict[str, Any] | None = None

    def load(self, params: Mapping[str, Any]) -> None:
        """Rebuild the task geometry for parameters w (a reset; initial placements are then
        overwritten by `set_state`)."""
        if self._loaded != dict(params):
            self._params = dict(params)
            self.env.reset()
            self._loaded = dict(params)

    def set_state(self, state: np.ndarray, spec: int) -> None:
        """Restore one recorded `mj_getState(spec)` vector and recompute the derived quantities."""
        physics = self.env.physics
        m, d = physics.model.ptr, physics.data.ptr
        expected = mujoco.mj_stateSize(m, spec)
        if len(state) != expected:
            raise ValueError(f"recorded state has {len(state)} numbers, this {self.family} model "
                             f"needs {expected}: recorded with a different model version?")
        mujoco.mj_setState(m, d, np.asarray(state, np.float64), spec)
        mujoco.mj_forward(m, d)

    def observation(self) -> dict[str, np.ndarray]:
        """The observation the environment reports for the current state."""
        return self.env.task.observation(self.env.physics)

    def render(self, height: int = 240, width: int = 320, camera: str = "overview") -> np.ndarray:
        """An RGB frame [H, W, 3] of the current state."""
        return self.env.physics.render(height=height, width=width, camera_id=camera)


def render_episode(episode: RecordedEpisode, steps: Sequence[int] | None = None, *,
                   height: int = 240, width: int = 320, camera: str = "overview",
                   restorer: SceneRestorer | None = None) -> np.ndarray:
    """Frames [N, H, W, 3] (uint8) of an episode at `steps` (default every t = 0..T)."""
    restorer = restorer if restorer is not None else SceneRestorer(episode.family)
    restorer.load(episode.params)
    frames = []
    for t in range(len(episode.states)) if steps is None else steps:
        restorer.set_state(episode.states[t], episode.state_spec)
        frames.append(restorer.render(height, width, camera))
    return np.stack(frames)


CAMERAS = ("overview", "top")
"""The cameras every tabletop scene defines (slidebench/envs/tabletop.py)."""
_FORMATS = (".mp4", ".gif", ".png")


def frame_size(text: str) -> tuple[int, int]:
    """argparse type: WIDTHxHEIGHT -> (width, height)."""
    width, _, height = text.partition("x")
    try:
        size = (int(width), int(height))
    except ValueError:
        size = (0, 0)
    if min(size) < 1:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected WIDTHxHEIGHT, e.g. 320x240")
    return size


def check_out(out: Path) -> None:
    """SystemExit naming `--out` unless frames can be written there (checked before rendering)."""
    suffix = Path(out).suffix.lower()
    if suffix not in _FORMATS:
        raise SystemExit(f"--out: unknown format {Path(out).suffix!r}; use .mp4, .gif or .png")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise SystemExit("writing .mp4 needs imageio-ffmpeg (pip install -e .[video]); "
                             "or ask for a .gif or a .png strip") from None


def write_frames(frames: np.ndarray, out: Path, fps: float) -> Path:
    """Write frames as .mp4 (imageio-ffmpeg), .gif (pillow) or a horizontal .png strip."""
    out = Path(out)
    check_out(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".png":
        from PIL import Image

        Image.fromarray(np.concatenate(list(frames), axis=1)).save(out)
    elif suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], loop=0,
                       duration=int(round(1000 / fps)))
    else:
        import imageio_ffmpeg

        height, width = frames.shape[1:3]
        writer = imageio_ffmpeg.write_frames(str(out), (width, height), fps=fps,
                                             macro_block_size=1, ffmpeg_log_level="error")
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
    return out


def _filters(items: Sequence[str]) -> dict[str, Any]:
    filters: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if not value:
            raise SystemExit(f"--where {item!r}: expected KEY=VALUE, e.g. phase=pretrain")
        filters[key] = (value.lower() == "true" if value.lower() in ("true", "false")
                        else int(value) if value.lstrip("-").isdigit() else value)
    return filters


def main(argv: Sequence[str] | None = None) -> Path | None:
    """The command line (see the module docstring); returns the written file."""
    parser = argparse.ArgumentParser(prog="python -m slidebench.replay",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a .mcap file, or a run directory")
    parser.add_argument("--episode", type=int, default=0,
                        help="which episode (position among those matching --where)")
    parser.add_argument("--out", type=Path, default=None, help=".mp4, .gif or .png (a strip)")
    parser.add_argument("--where", nargs="*", default=[], metavar="KEY=VALUE",
                        help="filters of read_episodes, e.g. phase=pretrain skill=3")
    parser.add_argument("--every", type=positive_int, default=1, help="render every k-th step")
    parser.add_argument("--size", type=frame_size, default=(320, 240),
                        help="WIDTHxHEIGHT of each frame (default 320x240)")
    parser.add_argument("--camera", default="overview", choices=CAMERAS)
    parser.add_argument("--list", action="store_true", help="list the episodes and exit")
    args = parser.parse_args(argv)
    if not args.list:
        if args.out is None:
            raise SystemExit("--out is required (clip.mp4, clip.gif or strip.png)")
        check_out(args.out)
    try:
        episodes = read_episodes(args.path, **_filters(args.where))
    except (FileNotFoundError, TypeError, ValueError) as error:
        raise SystemExit(f"error: {error}") from None
    if args.list:
        for i, e in enumerate(episodes):
            print(f"{i:4d}  {e.path.name}  {e.phase:8s} it={e.iteration:<8d} eval={e.evaluation!s:5s} "
                  f"skill={e.skill}  steps={e.steps}  return={e.episode_return:.3f}")
        return None
    if not 0 <= args.episode < len(episodes):
        raise SystemExit(f"--episode {args.episode}: {len(episodes)} episode(s) match "
                         f"(0..{len(episodes) - 1}); see --list")
    width, height = args.size
    episode = episodes[args.episode]
    steps = list(range(0, len(episode.states), args.every))
    frames = render_episode(episode, steps, height=height, width=width, camera=args.camera)
    out = write_frames(frames, args.out, fps=1.0 / (episode.control_timestep * args.every))
    print(f"wrote {out} ({len(frames)} frames of episode {args.episode}: {episode.phase}, "
          f"iteration {episode.iteration}, skill {episode.skill})")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
