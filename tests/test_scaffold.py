"""`python -m slidebench.methods new NAME`: the two files it writes, the names it refuses, and a
generated method passing the registry-wide contract tests as written.

The end-to-end test works in a copy of the checkout (package, tests, task files): a module
generated into the real package would be picked up by every other test in the session and by any
run sharing the checkout (and would mark their code version dirty).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import slidebench.methods.__main__ as scaffold_cli
from slidebench.methods.__main__ import PACKAGE_ROOT, main, scaffold

ROOT = Path(__file__).resolve().parents[1]
TINY = ["budget.pretrain_iters=0", "budget.target_iters=40", "budget.eval_every=20",
        "budget.eval_episodes=1", "budget.checkpoint_every=20", "record=false", "progress=false"]


def files(root: Path) -> set[str]:
    """Every file under `root` (bytecode caches aside), relative to it."""
    return {str(p.relative_to(root)) for p in root.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


def test_new_writes_the_module_and_the_config_and_nothing_else(tmp_path: Path) -> None:
    package = tmp_path / "slidebench"
    (package / "methods").mkdir(parents=True)
    (package / "conf" / "method").mkdir(parents=True)
    written = scaffold("my_method", package)
    assert written == [package / "methods" / "my_method.py",
                       package / "conf" / "method" / "my_method.yaml"]
    assert files(tmp_path) == {"slidebench/methods/my_method.py",
                               "slidebench/conf/method/my_method.yaml"}
    source = written[0].read_text()
    compile(source, str(written[0]), "exec")
    assert '@register("my_method")' in source and "class MyMethod:" in source
    assert "class MyMethodConfig(MethodConfig):" in source
    config = yaml.safe_load(written[1].read_text())
    assert config == {"defaults": ["/learner/stage@stage", "_self_"], "name": "my_method",
                      "spread": 1.0}


@pytest.mark.parametrize("name, message", [
    ("My-Method", "expected a lowercase Python identifier"),
    ("_hidden", "expected a lowercase Python identifier"),
    ("class", "not a keyword"),
    ("slide", "slide.py already exists"),
    ("taken", "already registered"),
    ("register", "slidebench.methods.register already names something else"),
    ("episode", "the generated class Episode would hide the Episode its module imports"),
])
def test_new_refuses_a_bad_name_in_one_line(name: str, message: str,
                                            capsys: pytest.CaptureFixture,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(scaffold_cli, "methods", lambda: {"slide": None, "taken": None})
    before = files(PACKAGE_ROOT)
    assert main(["new", name]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert files(PACKAGE_ROOT) == before


@pytest.mark.slow
def test_a_generated_method_passes_the_contract_as_written(tmp_path: Path) -> None:
    """In a copy of the checkout: `new probe` writes two files, lint-clean; the run command it
    prints runs; tests/test_methods.py then covers probe (registered, tiny runs through
    `slidebench.run.run`, an unknown method.* key refused, the contract it declares), and
    likewise the README's minimal adapter, which declares nothing."""
    checkout = tmp_path / "checkout"
    for folder in ("slidebench", "tests", "tasks"):
        shutil.copytree(ROOT / folder, checkout / folder,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", checkout)
    env = {**os.environ, "PYTHONPATH": str(checkout), "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}

    def python(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, *args], cwd=checkout, env=env, capture_output=True,
                              text=True, timeout=600)

    before = files(checkout)
    made = python("-m", "slidebench.methods", "new", "probe")
    assert made.returncode == 0, made.stderr[-3000:]
    assert files(checkout) - before == {"slidebench/methods/probe.py",
                                        "slidebench/conf/method/probe.yaml"}
    assert "wrote slidebench/methods/probe.py" in made.stdout
    lint = python("-m", "ruff", "check", "slidebench/methods/probe.py")
    assert lint.returncode == 0, lint.stdout

    command = re.search(r"python -m slidebench\.run [^#\n]*", made.stdout)
    assert command is not None, made.stdout
    ran = python(*shlex.split(command.group(0))[1:], *TINY, f"run_dir={tmp_path / 'run'}")
    assert ran.returncode == 0, ran.stderr[-3000:]
    assert (tmp_path / "run" / "status.json").is_file()

    readme = (ROOT / "tests" / "example_method.py").read_text()
    (checkout / "slidebench" / "methods" / "readme_example.py").write_text(
        readme + '\nfrom slidebench.methods import register\n\nregister("readme_example")(ExampleRandom)\n')
    (checkout / "slidebench" / "conf" / "method" / "readme_example.yaml").write_text(
        "name: readme_example\n")
    tests = python("-m", "pytest", "tests/test_methods.py", "-q", "-m", "", "-p", "no:cacheprovider",
                   "-k", "probe or readme_example or test_every_method_has_a_config")
    assert tests.returncode == 0, tests.stdout[-5000:]
    assert re.search(r"\b7 passed\b", tests.stdout), tests.stdout[-2000:]
