"""The newcomer's path (issue 16), replayed on a fresh copy of the checkout in CI-sized form.

The README's commands run verbatim where they are CI-sized (the smoke run and what it prints next,
the dry runs of the paper's sweeps, the smoke sweep with its results directory moved into the
copy), a method made by the scaffold goes through a run, a sweep of its own and the general
figure, and each bad input a user is likely to type stops with one line and exit status 2,
leaving no file behind. The copy holds what a fresh clone holds (tracked files and files git
would add), so whatever this machine left in results/ plays no part.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
pytestmark = pytest.mark.slow


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The checkout's files as a fresh clone would have them."""
    listed = subprocess.run(["git", "-C", str(CHECKOUT), "ls-files", "--cached", "--others",
                             "--exclude-standard", "-z"], capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    dest = tmp_path_factory.mktemp("clone")
    for name in filter(None, listed.stdout.split("\0")):
        source = CHECKOUT / name
        if source.is_file():                    # listed but deleted in the working tree: skip
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / name)
    return dest


def sh(clone: Path, command: str, expect: int = 0, timeout: float = 900) -> str:
    """Run a README command line (`python ...` is this interpreter) in the copy; its output."""
    words = command.split()
    if words[0] == "python":
        words[0] = sys.executable
    done = subprocess.run(words, cwd=clone, env=ENV, capture_output=True, text=True,
                          timeout=timeout)
    out = done.stdout + done.stderr
    assert done.returncode == expect, f"{command}: exit {done.returncode}\n{out[-3000:]}"
    return out


def test_the_copy_imports_its_own_package(clone: Path) -> None:
    out = subprocess.run([sys.executable, "-c", "import slidebench; print(slidebench.__file__)"],
                         cwd=clone, env=ENV, capture_output=True, text=True, check=True).stdout
    assert Path(out.strip()).resolve().is_relative_to(clone.resolve())


def test_the_readme_run_and_the_commands_it_prints_next(clone: Path) -> None:
    out = sh(clone, "python -m slidebench.run method=slide task=PushEnv-A seed=0 scale=smoke")
    run_dir = clone / "results" / "smoke" / "runs" / "slide" / "PushEnv-A" / "seed0"
    assert "run directory: results/smoke/runs/slide/PushEnv-A/seed0" in out
    assert "final evaluation return: " in out
    assert (run_dir / "status.json").is_file() and (run_dir / "skills.pt").is_file()
    follow = {line.split(": ", 1)[0]: line.split(": ", 1)[1]
              for line in out.splitlines() if line.startswith(("replay: ", "fig. 5: "))}
    assert set(follow) == {"replay", "fig. 5"}, out[-2000:]
    sh(clone, follow["replay"])
    assert (clone / "clip.gif").stat().st_size > 0
    sh(clone, follow["fig. 5"])
    assert (run_dir / "fig5.png").stat().st_size > 0
    again = sh(clone, "python -m slidebench.run method=slide task=PushEnv-A seed=0 scale=smoke")
    assert "already complete" in again                  # a finished run is not repeated


def test_the_paper_sweeps_plan_apart_from_the_committed_runs(clone: Path) -> None:
    out = sh(clone, "python -m slidebench.sweep sweeps/ablation_skills.yaml --dry-run")
    assert "scale=paper" in out and "results/paper/ablation_skills" in out
    assert "50 jobs: 50 pending" in out
    mini = sh(clone, "python -m slidebench.sweep sweeps/comparison.yaml scale=mini --dry-run")
    assert "results/mini/comparison" in mini and "220 jobs: 220 pending" in mini


def test_the_committed_figures_redraw_from_the_committed_runs(clone: Path) -> None:
    committed = (clone / "paper" / "fig6.png").read_bytes()
    out = sh(clone, "python -m slidebench.figures fig6 --results results/mini-legacy --out paper")
    assert "missing" not in out                         # every run of the grid is there
    redrawn = (clone / "paper" / "fig6.png").read_bytes()
    # same canvas (PNG width and height); the pixels may differ with another matplotlib build
    assert redrawn[16:24] == committed[16:24]


def test_the_readme_smoke_sweep(clone: Path) -> None:
    out = sh(clone, "python -m slidebench.sweep sweeps/ablation_skills.yaml scale=smoke seeds=[0] "
                    "results_dir=smoke-results")
    assert "10/10 jobs complete" in out, out[-2000:]
    assert len(list((clone / "smoke-results" / "smoke" / "ablation_skills").glob(
        "slide/PushEnv-A/K*/seed0/eval.csv"))) == 5


def test_a_scaffolded_method_runs_sweeps_and_is_drawn(clone: Path) -> None:
    out = sh(clone, "python -m slidebench.methods new mymethod")
    assert (clone / "slidebench" / "methods" / "mymethod.py").is_file()
    assert (clone / "slidebench" / "conf" / "method" / "mymethod.yaml").is_file()
    assert "python -m slidebench.run method=mymethod" in out
    sh(clone, "python -m slidebench.run method=mymethod task=PushEnv-B scale=smoke")
    (clone / "sweeps" / "mine.yaml").write_text(
        "description: my method on two targets\nmethods: [mymethod, sac]\n"
        "tasks: [PushEnv-B, TidyEnv-B]\nseeds: [0, 1]\ndefaults: {scale: smoke}\n")
    out = sh(clone, "python -m slidebench.sweep sweeps/mine.yaml")
    assert "8/8 jobs complete" in out, out[-2000:]
    sh(clone, "python -m slidebench.figures curves results/smoke/mine")
    assert (clone / "results" / "smoke" / "mine" / "curves.png").stat().st_size > 0
    typo = sh(clone, "python -m slidebench.run method=mymethod task=PushEnv-B scale=smoke "
                     "+method.not_a_key=1", expect=2)
    assert _one_error_line(typo) and "not_a_key" in typo


def _one_error_line(out: str) -> bool:
    lines = [line for line in out.splitlines() if line.strip()]
    return len(lines) == 1 and lines[0].startswith("error:")


@pytest.mark.parametrize("words, names", [
    ("method=nope", "nope"),
    ("scale=huge", "huge"),
    ("not_a_key=1", "not_a_key"),
    ("method.n_skills=0", "method.n_skills"),
    ("run_dir=README.md/run", "run_dir"),
    ("results_dir=README.md", "results_dir"),
])
def test_each_bad_run_input_is_one_line_and_exit_2(clone: Path, words: str, names: str) -> None:
    before = _files(clone)
    out = sh(clone, f"python -m slidebench.run method=slide task=PushEnv-A scale=smoke {words}",
             expect=2)
    assert _one_error_line(out), out
    assert names in out
    assert _files(clone) == before                      # nothing left behind


def test_a_sweep_into_a_file_is_one_line_and_exit_2(clone: Path) -> None:
    before = _files(clone)
    out = sh(clone, "python -m slidebench.sweep sweeps/ablation_skills.yaml scale=smoke "
                    "results_dir=README.md", expect=2)
    assert "results_dir" in out and len([line for line in out.splitlines() if line.strip()]) == 1, out
    assert _files(clone) == before
