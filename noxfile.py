"""Sessions: tests, smoke, run, demo, lint, figures, reproduce-fig6/7, slurm.

Every session runs in one shared environment, `.nox/shared` (torch alone is ~1.7 GB; a venv per
session reinstalled it for each). It is built on first use and rebuilt only when pyproject.toml or
the torch pin changes; the package is installed editable, so code changes need no reinstall. Torch
is the CPU wheel (`torch==2.13.0`): an unpinned torch would pull a multi-GB CUDA build.
"""

import hashlib
import os
import sys
from pathlib import Path

import nox

nox.options.sessions = ["lint", "tests"]

TORCH = "torch==2.13.0"
FIGURES = ("python", "-m", "slidebench.figures")
ENV = {"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
SHARED = Path(".nox") / "shared"
STAMP = SHARED / "slidebench-installed"
shared_session = nox.session(venv_backend="none")   # every session runs in SHARED (`install`)


def install(session: nox.Session) -> None:
    """Build or refresh the shared environment, then put it first on the session's PATH."""
    wanted = hashlib.sha256(Path("pyproject.toml").read_bytes() + TORCH.encode()).hexdigest()
    python = SHARED / "bin" / "python"
    if not (STAMP.is_file() and STAMP.read_text() == wanted and python.is_file()):
        if not python.is_file():
            # virtualenv comes with nox, and unlike the venv module needs no ensurepip from the OS
            session.run(sys.executable, "-m", "virtualenv", "--quiet", str(SHARED), external=True)
        session.run(str(python), "-m", "pip", "install", "--quiet", TORCH, external=True)
        session.run(str(python), "-m", "pip", "install", "--quiet", "-e", ".[dev]", external=True)
        STAMP.write_text(wanted)
    session.env.update(ENV, VIRTUAL_ENV=str(SHARED.resolve()),
                       PATH=os.pathsep.join([str((SHARED / "bin").resolve()), os.environ["PATH"]]))


def shared_run(session: nox.Session, program: str, *args: str, **kwargs: object) -> None:
    """`session.run` in the shared environment: its own programs first, then the system's."""
    local = SHARED / "bin" / program
    session.run(str(local) if local.is_file() else program, *args, external=True, **kwargs)


@shared_session
def tests(session: nox.Session) -> None:
    """The fast tier of the test suite: everything but the tests marked slow. `-- -m slow` runs
    the slow tier (end-to-end runs, sweeps, learning tests) in the same environment, `-- -m ""`
    everything; CI runs both tiers."""
    install(session)
    shared_run(session, "pytest", "-q", "-m", "not slow", *session.posargs)


@shared_session
def smoke(session: nox.Session) -> None:
    """End-to-end check for CI: the demo, then one seed of the whole comparison sweep at
    scale=smoke (all six methods x six targets, 44 jobs, ~7 min on 2 cores), then Fig. 6 from it."""
    install(session)
    shared_run(session, "python", "-m", "slidebench.demo", "--episodes", "2")
    results = session.create_tmp() + "/smoke-results"
    shared_run(session, "python", "-m", "slidebench.sweep", "sweeps/comparison.yaml", "scale=smoke",
               "seeds=[0]", f"results_dir={results}", *session.posargs)
    shared_run(session, *FIGURES, "fig6", "--results", f"{results}/smoke", "--out",
               f"{results}/paper", "--allow-missing")


@shared_session
def run(session: nox.Session) -> None:
    """One run: SLIDE pre-training on PushEnv, then the target stage on PushEnv-A (scale=smoke by
    default; any `python -m slidebench.run` overrides after `--`)."""
    install(session)
    args = session.posargs or ["method=slide", "task=PushEnv-A", "seed=0", "scale=smoke"]
    shared_run(session, "python", "-m", "slidebench.run", *args)


@shared_session
def demo(session: nox.Session) -> None:
    """Roll out the scripted oracle on every target task and print returns."""
    install(session)
    shared_run(session, "python", "-m", "slidebench.demo", *session.posargs)


@shared_session
def lint(session: nox.Session) -> None:
    """ruff over everything, mypy over the package."""
    install(session)
    shared_run(session, "ruff", "check", "slidebench", "tests", "noxfile.py")
    shared_run(session, "mypy", "slidebench")


# --- Figures and reproductions (issue 7) -----------------------------------------------------

SWEEP_DEFAULTS = ("scale=mini", "launcher=local")
FIG6_SWEEPS = ("comparison",)
FIG7_SWEEPS = ("ablation_terms", "ablation_skills", "ablation_entropy")

# Prints the number of jobs and an estimated time for `python -m slidebench.sweep SWEEP WORDS...`:
# iterations still to run x seconds per iteration (timed from this sweep's completed jobs, else
# DEFAULT_S_PER_ITER: SLIDE at scale=mini (compiled updates) on the 2-core development machine,
# start-up included)
# / the jobs run at once (local: max_parallel or the cores; slurm: array_parallelism).
ESTIMATE = """
import sys
from slidebench import results
from slidebench.sweep.__main__ import prepare
from slidebench.sweep.launch import cores
from slidebench.sweep.plan import disk_state
DEFAULT_S_PER_ITER = 0.015   # 12 ms per iteration at 5 ms physics (bench iteration), + start-up
sweep, plan = prepare(sys.argv[1], sys.argv[2:])
done = [r for r in plan if disk_state(r) == "complete"]
todo = [r for r in plan if disk_state(r) != "complete"]
seconds = sum(float(results.status_info(r.path).get("seconds") or 0) for r in done)
iters = sum(r.total for r in done)
rate, source = (seconds / iters, "timed from its completed jobs") if iters and seconds else \\
    (DEFAULT_S_PER_ITER, "a default rate; no job of this sweep has completed yet")
if sweep.launcher == "slurm":
    parallel = sweep.slurm.array_parallelism
else:
    parallel = sweep.local.max_parallel or cores()
left = sum(r.total for r in todo)
hours = left * rate / max(1, min(parallel, max(1, len(todo)))) / 3600
print(f"[estimate] {sweep.name}: {len(plan)} jobs ({len(done)} complete, {len(todo)} to run), "
      f"{left:,} iterations left, {rate:.3f} s/iteration ({source}), {parallel} at once: "
      f"about {hours:.1f} h")
"""


def _sweep_words(posargs: list[str]) -> list[str]:
    """SWEEP_DEFAULTS with every key the command line names replaced by the command line's value."""
    given = {word.split("=", 1)[0] for word in posargs if "=" in word}
    return [d for d in SWEEP_DEFAULTS if d.split("=", 1)[0] not in given] + list(posargs)


def _word(words: list[str], key: str, default: str) -> str:
    """The value of the last `key=VALUE` word (else `default`)."""
    found = [w.split("=", 1)[1] for w in words if w.startswith(f"{key}=")]
    return found[-1] if found else default


def _reproduce(session: nox.Session, sweeps: tuple[str, ...], commands: tuple[str, ...]) -> None:
    """Plan (dry-run table and estimate), run (resuming what is there) and draw."""
    install(session)
    words = _sweep_words(session.posargs)
    root = _word(words, "results_dir", "results")    # the oracle table lives here, the runs in
    results = f"{root}/{_word(words, 'scale', 'mini')}"  # the scale's folder beneath it
    for sweep in sweeps:
        shared_run(session, "python", "-m", "slidebench.sweep", f"sweeps/{sweep}.yaml", *words, "--dry-run")
        shared_run(session, "python", "-c", ESTIMATE, f"sweeps/{sweep}.yaml", *words)
    for sweep in sweeps:
        shared_run(session, "python", "-m", "slidebench.sweep", f"sweeps/{sweep}.yaml", *words)
    shared_run(session, *FIGURES, "oracle", "--if-stale", "--results", root)
    for command in commands:
        shared_run(session, *FIGURES, command, "--results", results, "--out", "paper")


SPOTCHECK = Path("results/paper/spotcheck")
SPOTCHECK_OUT = "paper/spotcheck"


PROBES = Path("results/paper/probes")


def pretrainings(method: str, root: Path = SPOTCHECK) -> list[str]:
    """The committed pre-training runs of `method` under a sweep folder (those with their
    skills.pt); `method="*"` for every method's."""
    return sorted(p.parent.as_posix() for p in root.glob(f"{method}/*/*/seed*/skills.pt"))


def has_evaluations(root: Path = SPOTCHECK) -> bool:
    """Whether any committed run under a sweep folder has evaluated (a target run: its curves
    are drawn)."""
    return any(len(p.read_text().splitlines()) > 1 for p in root.glob("*/*/*/seed*/eval.csv"))


@shared_session
def figures(session: nox.Session) -> None:
    """Redraw every figure, the statistics and paper/REPORT.md from the committed results
    (results/mini-legacy: runs of an older code version, see README; `-- --results results/mini`
    for a fresh laptop-scale reproduction's), and the paper-budget spot check's figures from
    results/paper/spotcheck: each pre-training's figure (Uniform's in paper/spotcheck/uniform, a
    probe's of results/paper/probes in paper/spotcheck/<its variant>), how often their skills
    earned reward side by side, each family's pre-trained skills alone on its multi-mode target
    (rolled out once, then cached in the run), Fig. 5 from SLIDE's last recordings, the target runs' curves
    against the oracle (a probe's in paper/spotcheck/probes), and the
    scale=lab choice once every spot-check run is complete."""
    install(session)
    runs = pretrainings("slide")
    if runs:
        shared_run(session, *FIGURES, "pretraining", *runs, "--out", SPOTCHECK_OUT)
        shared_run(session, *FIGURES, "fig5", *runs, "--out", SPOTCHECK_OUT)
        shared_run(session, *FIGURES, "budget", success_codes=[0, 1])
    uniform = pretrainings("uniform")    # the same figure, to set SLIDE's beside
    if uniform:
        shared_run(session, *FIGURES, "pretraining", *uniform, "--out", f"{SPOTCHECK_OUT}/uniform")
    probes = pretrainings("*", PROBES)     # each in paper/spotcheck/<its variant>
    for probe in probes:
        shared_run(session, *FIGURES, "pretraining", probe, "--out",
                   f"{SPOTCHECK_OUT}/{Path(probe).parts[-2]}")
    if runs or uniform:
        shared_run(session, *FIGURES, "feasibility", *runs, *uniform, *probes, "--out",
                   SPOTCHECK_OUT)
    for family in sorted({Path(run).parts[-3] for run in [*runs, *uniform]}):
        # each family's skills alone on its multi-mode target, from each run's cached rollout
        shared_run(session, *FIGURES, "skills",
                   *(run for run in [*runs, *uniform] if Path(run).parts[-3] == family),
                   "--target", f"{family}-A", "--out", SPOTCHECK_OUT, "--if-stale")
    if has_evaluations():
        shared_run(session, *FIGURES, "curves", SPOTCHECK.as_posix(), "--out", SPOTCHECK_OUT)
    if has_evaluations(PROBES):          # target runs from a probe's skills
        shared_run(session, *FIGURES, "curves", PROBES.as_posix(), "--out",
                   f"{SPOTCHECK_OUT}/probes")
    shared_run(session, *FIGURES, "all", "--results", "results/mini-legacy", "--out", "paper",
               *session.posargs)


@nox.session(venv_backend="none", name="reproduce-fig6")
def reproduce_fig6(session: nox.Session) -> None:
    """Run sweeps/comparison.yaml, then draw Fig. 6 and the profile (`-- scale=paper launcher=slurm`).

    Defaults: scale=mini launcher=local; command-line words replace them key by key."""
    _reproduce(session, FIG6_SWEEPS, ("fig6", "profile"))


@nox.session(venv_backend="none", name="reproduce-fig7")
def reproduce_fig7(session: nox.Session) -> None:
    """The three ablation sweeps (defaults as reproduce-fig6), then Fig. 7."""
    _reproduce(session, FIG7_SWEEPS, ("fig7",))


# --- A real Slurm on localhost (issue 5) -------------------------------------------------------

SLURM_DIR = "/tmp/slidebench-slurm"


@shared_session
def slurm(session: nox.Session) -> None:
    """Stand up a single-node Slurm (needs root and apt), run a smoke sweep and a preempted,
    requeued run through it, check the results, stop the daemons it started."""
    install(session)
    env = {**ENV, "SLURM_DIR": SLURM_DIR, "SLURM_CONF": f"{SLURM_DIR}/slurm.conf", "SLIDEBENCH_SLURM": "1"}
    shared_run(session, "bash", ".ci/slurm_up.sh", env=env)
    try:
        shared_run(session, "pytest", "-q", "tests/test_sweep.py", "-k", "slurm", *session.posargs, env=env)
    finally:
        shared_run(session, "bash", ".ci/slurm_down.sh", env=env)
