"""Sessions: tests, smoke, lint, demo (and later: figures, reproduce-fig6/7, slurm).

Every session installs the CPU wheel of torch first (`torch==2.13.0`): an unpinned torch would pull
a multi-GB CUDA build.
"""

import nox

nox.options.reuse_existing_virtualenvs = True
nox.options.sessions = ["lint", "tests"]

TORCH = "torch==2.13.0"
ENV = {"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}


def install(session: nox.Session, extras: str = "dev") -> None:
    session.install(TORCH)
    session.install("-e", f".[{extras}]")


@nox.session
def tests(session: nox.Session) -> None:
    """The full test suite (CI-sized: learning tests run at tiny budgets)."""
    install(session)
    session.run("pytest", "-q", *session.posargs, env=ENV)


@nox.session
def smoke(session: nox.Session) -> None:
    """Fast end-to-end check: the demo with few episodes."""
    install(session)
    session.run("python", "-m", "slidebench.demo", "--episodes", "2", env=ENV)


@nox.session
def demo(session: nox.Session) -> None:
    """Roll out the scripted oracle on every target task and print returns."""
    install(session)
    session.run("python", "-m", "slidebench.demo", *session.posargs, env=ENV)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff over everything, mypy over the public modules."""
    install(session)
    session.run("ruff", "check", "slidebench", "tests", "noxfile.py")
    session.run("mypy", "slidebench/envs", "slidebench/nets.py")
