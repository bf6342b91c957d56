"""Sessions: tests, smoke, lint, demo (and later: figures, reproduce-fig6/7, slurm).

Every session installs the CPU wheel of torch first (`torch==2.13.0`): an unpinned torch would pull
a multi-GB CUDA build.
"""

import nox

nox.options.reuse_existing_virtualenvs = True
nox.options.sessions = ["lint", "tests"]

TORCH = "torch==2.13.0"
FIGURES = ("python", "-m", "slidebench.figures")
ENV = {"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}


def install(session: nox.Session, extras: str = "dev") -> None:
    session.install(TORCH)
    session.install("-e", f".[{extras}]")


@nox.session
def tests(session: nox.Session) -> None:
    """The fast tier of the test suite: everything but the tests marked slow. `-- -m slow` runs
    the slow tier (end-to-end runs, sweeps, learning tests) in the same environment, `-- -m ""`
    everything; CI runs both tiers."""
    install(session)
    session.run("pytest", "-q", "-m", "not slow", *session.posargs, env=ENV)


@nox.session
def smoke(session: nox.Session) -> None:
    """End-to-end check for CI: the demo, then one seed of the whole comparison sweep at
    scale=smoke (all six methods x six targets, 44 jobs, ~7 min on 2 cores), then Fig. 6 from it."""
    install(session)
    session.run("python", "-m", "slidebench.demo", "--episodes", "2", env=ENV)
    results = session.create_tmp() + "/smoke-results"
    session.run("python", "-m", "slidebench.sweep", "sweeps/comparison.yaml", "scale=smoke",
                "seeds=[0]", f"results_dir={results}", *session.posargs, env=ENV)
    session.run(*FIGURES, "fig6", "--results", results, "--out", f"{results}/paper",
                "--allow-missing", env=ENV)


@nox.session
def run(session: nox.Session) -> None:
    """One run: SLIDE pre-training on PushEnv, then the target stage on PushEnv-A (scale=smoke by
    default; any `python -m slidebench.run` overrides after `--`)."""
    install(session)
    args = session.posargs or ["method=slide", "task=PushEnv-A", "seed=0", "scale=smoke",
                               "run_dir=results/runs/quickstart"]
    session.run("python", "-m", "slidebench.run", *args, env=ENV)


@nox.session
def demo(session: nox.Session) -> None:
    """Roll out the scripted oracle on every target task and print returns."""
    install(session)
    session.run("python", "-m", "slidebench.demo", *session.posargs, env=ENV)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff over everything, mypy over the package."""
    install(session)
    session.run("ruff", "check", "slidebench", "tests", "noxfile.py")
    session.run("mypy", "slidebench")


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


def _results_dir(words: list[str]) -> str:
    """The results root the sweep writes (its `results_dir=PATH` word, else results/)."""
    found = [w.split("=", 1)[1] for w in words if w.startswith("results_dir=")]
    return found[-1] if found else "results"


def _reproduce(session: nox.Session, sweeps: tuple[str, ...], commands: tuple[str, ...]) -> None:
    """Plan (dry-run table and estimate), run (resuming what is there) and draw."""
    install(session)
    words = _sweep_words(session.posargs)
    results = _results_dir(words)
    for sweep in sweeps:
        session.run("python", "-m", "slidebench.sweep", f"sweeps/{sweep}.yaml", *words, "--dry-run", env=ENV)
        session.run("python", "-c", ESTIMATE, f"sweeps/{sweep}.yaml", *words, env=ENV)
    for sweep in sweeps:
        session.run("python", "-m", "slidebench.sweep", f"sweeps/{sweep}.yaml", *words, env=ENV)
    session.run(*FIGURES, "oracle", "--if-stale", "--results", results, env=ENV)
    for command in commands:
        session.run(*FIGURES, command, "--results", results, "--out", "paper", env=ENV)


@nox.session
def figures(session: nox.Session) -> None:
    """Redraw every figure, the statistics and paper/REPORT.md from the results already there."""
    install(session)
    session.run(*FIGURES, "all", "--results", "results", "--out", "paper", *session.posargs, env=ENV)


@nox.session(name="reproduce-fig6")
def reproduce_fig6(session: nox.Session) -> None:
    """Run sweeps/comparison.yaml, then draw Fig. 6 and the profile (`-- scale=paper launcher=slurm`).

    Defaults: scale=mini launcher=local; command-line words replace them key by key."""
    _reproduce(session, FIG6_SWEEPS, ("fig6", "profile"))


@nox.session(name="reproduce-fig7")
def reproduce_fig7(session: nox.Session) -> None:
    """The three ablation sweeps (defaults as reproduce-fig6), then Fig. 7."""
    _reproduce(session, FIG7_SWEEPS, ("fig7",))


# --- A real Slurm on localhost (issue 5) -------------------------------------------------------

SLURM_DIR = "/tmp/slidebench-slurm"


@nox.session
def slurm(session: nox.Session) -> None:
    """Stand up a single-node Slurm (needs root and apt), run a smoke sweep and a preempted,
    requeued run through it, check the results, stop the daemons it started."""
    install(session)
    env = {**ENV, "SLURM_DIR": SLURM_DIR, "SLURM_CONF": f"{SLURM_DIR}/slurm.conf", "SLIDEBENCH_SLURM": "1"}
    session.run("bash", ".ci/slurm_up.sh", env=env, external=True)
    try:
        session.run("pytest", "-q", "tests/test_sweep.py", "-k", "slurm", *session.posargs, env=env)
    finally:
        session.run("bash", ".ci/slurm_down.sh", env=env, external=True)
