"""Figures, missing-run reporting, the command dispatcher and the report's verdict rules.

Every figure is built from a small synthetic results fixture (tests/synthetic_results.py), in the
shape `slidebench.results.load` returns, and through a results tree read by that loader.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import synthetic_results as synthetic

from slidebench.figures import __main__ as cli
from slidebench.figures import claims, data, fig6, fig7, plotting, profiles, report, summary
from slidebench.figures.claims import Verdict
from slidebench.figures.data import MissingRunsError
from slidebench.figures.stats import Interval
from slidebench.results import RESULT_COLUMNS, RUN_KEYS
from slidebench.sweep import spec
from slidebench.sweep.spec import SweepError

ITERS = (0, 500, 1000, 1500, 2000)
REPS = {"reps": 500}


@pytest.fixture(autouse=True)
def low_dpi(monkeypatch: pytest.MonkeyPatch) -> None:
    """Same figures, fewer pixels: the tests check they build, not how sharp they are."""
    monkeypatch.setattr(plotting, "DPI", 40)


@pytest.fixture(scope="module")
def frame() -> pd.DataFrame:
    return synthetic.synthetic_frame(iterations=ITERS)


@pytest.fixture(scope="module")
def oracle() -> pd.DataFrame:
    return synthetic.oracle_table()


def _built(paths: list[Path], name: str) -> None:
    assert sorted(p.name for p in paths) == [f"{name}.pdf", f"{name}.png"]
    for p in paths:
        assert p.is_file() and p.stat().st_size > 1000, p
    png = next(p for p in paths if p.suffix == ".png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert next(p for p in paths if p.suffix == ".pdf").read_bytes()[:5] == b"%PDF-"


def _drop(frame: pd.DataFrame, sweep: str, method: str, task: str, variant: str, seed: int) -> pd.DataFrame:
    hit = ((frame["sweep"] == sweep) & (frame["method"] == method) & (frame["task"] == task)
           & (frame["variant"] == variant) & (frame["seed"] == seed))
    assert hit.any()
    return frame[~hit]


# --------------------------------------------------------------------------------------------
# Figures


def test_fig6_builds(tmp_path: Path, frame: pd.DataFrame, oracle: pd.DataFrame) -> None:
    _built(fig6.draw(frame, oracle, tmp_path), "fig6")


def test_fig7_builds(tmp_path: Path, frame: pd.DataFrame, oracle: pd.DataFrame) -> None:
    _built(fig7.draw(frame, oracle, tmp_path), "fig7")


def test_profile_builds(tmp_path: Path, frame: pd.DataFrame, oracle: pd.DataFrame) -> None:
    final, missing = summary.final_scores(frame, oracle, data.expected_grid("comparison"))
    assert not missing and len(final) == 6 * 6 * 5
    _built(profiles.draw(final, tmp_path, reps=200), "profile")


@pytest.mark.parametrize("figure", ["fig6", "fig7", "profile"])
def test_the_same_results_redraw_byte_identical_files(tmp_path: Path, frame: pd.DataFrame,
                                                      oracle: pd.DataFrame, figure: str) -> None:
    """No creation dates, no random jitter: redrawing committed figures shows no diff."""
    def draw(out: Path) -> list[Path]:
        if figure == "profile":
            final, _ = summary.final_scores(frame, oracle, data.expected_grid("comparison"))
            return profiles.draw(final, out, reps=200)
        return {"fig6": fig6, "fig7": fig7}[figure].draw(frame, oracle, out)
    first, second = draw(tmp_path / "a"), draw(tmp_path / "b")
    for a, b in zip(sorted(first), sorted(second), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
        assert b"CreationDate" not in a.read_bytes(), a.name


def test_a_missing_run_is_named_in_the_error(tmp_path: Path, frame: pd.DataFrame,
                                             oracle: pd.DataFrame) -> None:
    lacking = _drop(frame, "comparison", "sac", "PushEnv-B", "default", 3)
    named = r"comparison/sac/PushEnv-B/default/seed3 \(no results\)"
    with pytest.raises(MissingRunsError, match=named) as err:
        fig6.draw(lacking, oracle, tmp_path)
    assert len(err.value.missing) == 1
    assert not (tmp_path / "fig6.png").exists()
    lacking = _drop(frame, "ablation_skills", "slide", "PushEnv-A", "K64", 0)
    with pytest.raises(MissingRunsError, match="ablation_skills/slide/PushEnv-A/K64/seed0"):
        fig7.draw(lacking, oracle, tmp_path)


def test_an_unfinished_run_is_named_with_its_state(tmp_path: Path, frame: pd.DataFrame,
                                                   oracle: pd.DataFrame) -> None:
    running = frame.copy()
    hit = (running["method"] == "dads") & (running["task"] == "TidyEnv-C") & (running["seed"] == 1)
    running.loc[hit, "status"] = "running"
    named = r"comparison/dads/TidyEnv-C/default/seed1 \(status 'running'\)"
    with pytest.raises(MissingRunsError, match=named):
        fig6.draw(running, oracle, tmp_path)


def test_allow_missing_warns_by_name_and_draws(tmp_path: Path, frame: pd.DataFrame,
                                               oracle: pd.DataFrame) -> None:
    lacking = _drop(frame, "comparison", "hrl", "TidyEnv-A", "default", 4)
    lacking = lacking[~((lacking["method"] == "uniform") & (lacking["task"] == "PushEnv-C"))]
    with pytest.warns(UserWarning, match="comparison/hrl/TidyEnv-A/default/seed4") as record:
        _built(fig6.draw(lacking, oracle, tmp_path, allow_missing=True), "fig6")
    assert "comparison/uniform/PushEnv-C/default/seed{0,1,2,3,4}" in str(record[0].message)
    no_full = lacking[~((lacking["sweep"] == "ablation_terms") & (lacking["variant"] == "full"))]
    with pytest.warns(UserWarning, match=r"ablation_terms/slide/PushEnv-A/full/seed\{0,1,2,3,4\}"):
        _built(fig7.draw(no_full, oracle, tmp_path, allow_missing=True), "fig7")


def test_fig7_draws_the_ablations_that_have_results(tmp_path: Path, oracle: pd.DataFrame,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """One ablation's results draw its panel and name the other two in one line; a drawn ablation
    lacking runs is summarised per variant; no ablation results at all is one line and exit 2.
    Results other than the default results/ get their figure beside them, never in paper/."""
    monkeypatch.chdir(tmp_path)
    skills = synthetic.synthetic_frame(iterations=ITERS, sweeps=("ablation_skills",))
    root = synthetic.write_tree(skills, tmp_path / "mine")
    oracle.reset_index().to_csv(root / data.ORACLE_FILE, index=False)
    assert cli.main(["fig7", "--results", str(root)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("fig7: skipped 2 of 3 panels (Objective terms, Target intra-skill entropy): "
                             "no results of ablation_terms, ablation_entropy")
    assert err[0].endswith(f"in {root} (make them with `python -m slidebench.sweep sweeps/SWEEP.yaml` "
                           "for SWEEP in ablation_terms, ablation_entropy)")
    _built(sorted(root.glob("fig7.*")), "fig7")
    png = (root / "fig7.png").read_bytes()
    assert int.from_bytes(png[16:20], "big") == int(4.5 * plotting.DPI)       # one panel wide
    assert not (tmp_path / "paper").exists()

    partial = skills[skills["variant"] != "K1"]
    for seed in (1, 3):
        partial = _drop(partial, "ablation_skills", "slide", "PushEnv-A", "K4", seed)
    assert cli.main(["fig7", "--results", str(synthetic.write_tree(partial, tmp_path / "partial"))]) == 1
    err = capsys.readouterr().err
    assert "7 of 25 expected runs missing" in err and len(err.splitlines()) == 5, err
    assert "ablation_skills/slide/PushEnv-A/K1/seed{0,1,2,3,4} (no results)" in err
    assert "ablation_skills/slide/PushEnv-A/K4/seed{1,3} (no results)" in err

    (tmp_path / "none").mkdir()
    assert cli.main(["fig7", "--results", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(
        "fig7: error: no results of ablation_terms, ablation_skills, ablation_entropy in ")
    assert cli.run("fig7", ["--results", str(tmp_path / "none")], skip_empty=True) == 0     # in `all`
    assert capsys.readouterr().err.startswith("fig7: skipped: no results of")
    assert plotting.parse("fig7", "", []).out == plotting.PAPER                  # the default results/mini
    assert plotting.parse("fig7", "", ["--results", "./results/mini/"]).out == plotting.PAPER
    assert plotting.parse("fig7", "", ["--results", "results/paper"]).out == Path("results/paper")
    assert plotting.parse("fig7", "", ["--results", "mine"]).out == Path("mine")


def test_missing_oracle_is_an_error_unless_allowed(tmp_path: Path, frame: pd.DataFrame) -> None:
    with pytest.raises(FileNotFoundError, match="figures oracle"):
        fig6.draw(frame, None, tmp_path)
    with pytest.raises(FileNotFoundError, match="figures oracle"):
        data.require_oracle(tmp_path)
    with pytest.warns(UserWarning, match="oracle"):
        _built(fig7.draw(frame, None, tmp_path, allow_missing=True), "fig7")


def test_a_stale_oracle_table_is_flagged_and_refreshed_only_then(tmp_path: Path, oracle: pd.DataFrame,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from slidebench.figures import oracle as oracle_command

    table = oracle.reset_index().assign(fingerprint=data.env_fingerprint())
    table.to_csv(tmp_path / data.ORACLE_FILE, index=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                            # current: no warning
        assert data.read_oracle(tmp_path) is not None
    assert oracle_command.main(["--if-stale", "--results", str(tmp_path)]) == 0   # no rollout
    assert "up to date" in capsys.readouterr().out
    table.assign(fingerprint="0123456789ab").to_csv(tmp_path / data.ORACLE_FILE, index=False)
    with pytest.warns(UserWarning, match="refresh it"):
        data.read_oracle(tmp_path)
    assert len(data.env_fingerprint()) == 12


def test_runs_beyond_the_grid_are_not_drawn_and_columns_are_checked(frame: pd.DataFrame) -> None:
    extra = pd.concat([frame, frame[frame["seed"] == 0].assign(seed=9)], ignore_index=True)
    rows, missing = data.complete_runs(extra, data.expected_grid("comparison"))
    assert not missing and set(rows["seed"]) == {0, 1, 2, 3, 4}
    with pytest.raises(ValueError, match="average_return"):
        data.check_columns(frame.drop(columns=["average_return"]))
    # one column contract: the loader's; the figures read all of it but `episodes`
    assert data.RUN_KEYS == RUN_KEYS
    assert [c for c in RESULT_COLUMNS if c != "episodes"] == list(data.COLUMNS)


def test_expected_grid_is_the_sweep_files_grid(tmp_path: Path) -> None:
    """The figures expect the runs the sweep files name, read by the sweep runner's parser (the
    same variant names, so the same results folders); without a file in --sweeps, the checkout's."""
    # the checkout's sweep files hold the paper's grid
    assert data.METHODS == ("slide", "sac", "hrl", "diayn", "dads", "uniform")
    assert data.TARGETS == ("PushEnv-A", "PushEnv-B", "PushEnv-C", "TidyEnv-A", "TidyEnv-B", "TidyEnv-C")
    assert data.SEEDS == (0, 1, 2, 3, 4) and data.ABLATION_TASK == "PushEnv-A"
    assert data.ABLATIONS == {
        "ablation_terms": ("full", "no_inter_skill_diversity", "no_intra_skill_diversity", "no_feasibility"),
        "ablation_skills": ("K1", "K4", "K16", "K64", "K256"),
        "ablation_entropy": ("H1", "H2", "H3", "H4", "H5")}
    checkout = spec.sweeps_dir()
    for sweep in data.SWEEPS:
        sweep_file = spec.load_sweep(checkout / f"{sweep}.yaml", methods=None, tasks=None, scales=None)
        grid = data.expected_grid(sweep, tmp_path)                  # no file there: the checkout's
        pd.testing.assert_frame_equal(grid, data.expected_grid(sweep, checkout))
        pd.testing.assert_frame_equal(grid, data.expected_grid(sweep))
        assert list(grid.columns) == list(RUN_KEYS) and set(grid["sweep"]) == {sweep}
        assert list(dict.fromkeys(grid["variant"])) == list(sweep_file.variants)
        assert len(grid) == (len(sweep_file.methods) * len(sweep_file.tasks) * len(sweep_file.variants)
                             * len(sweep_file.seeds))
    assert len(data.expected_grid("comparison")) == 6 * 6 * 5
    (tmp_path / "ablation_skills.yaml").write_text(
        "methods: [slide]\ntasks: [PushEnv-A]\nseeds: [0, 1, 2]\n"
        "axes:\n  skills: {K1: [method.n_skills=1], K64: [method.n_skills=64]}\n")
    grid = data.expected_grid("ablation_skills", tmp_path)
    assert list(dict.fromkeys(grid["variant"])) == ["K1", "K64"] and sorted(set(grid["seed"])) == [0, 1, 2]
    (tmp_path / "comparison.yaml").write_text("methods: [slide, sac]\ntasks: [PushEnv-B]\nseeds: [0]\n")
    grid = data.expected_grid("comparison", tmp_path)
    assert list(grid["method"]) == ["slide", "sac"] and set(grid["variant"]) == {"default"}
    (tmp_path / "ablation_entropy.yaml").write_text(        # a method the registry lacks is fine here
        "methods: [mine]\ntasks: [PushEnv-A]\nseeds: [0]\ndefaults: {scale: huge}\n"
        "axes:\n  a: {x: [], y: []}\n  b: {p: []}\n")
    grid = data.expected_grid("ablation_entropy", tmp_path)
    assert list(grid["variant"]) == ["x-p", "y-p"] and set(grid["method"]) == {"mine"}
    (tmp_path / "ablation_terms.yaml").write_text("grid: [something, else]\n")
    with pytest.raises(SweepError, match="unknown key"):          # the sweep runner's own error
        data.expected_grid("ablation_terms", tmp_path)
    (tmp_path / "ablation_skills.yaml").write_text(
        "methods: [slide]\ntasks: [PushEnv-A]\nseeds: [0, 0, 1]\n"
        "axes:\n  skills: {K1: [method.n_skills=1]}\n")
    with pytest.raises(SweepError, match="seeds repeated"):
        data.expected_grid("ablation_skills", tmp_path)
    with pytest.raises(ValueError, match="unknown sweep"):
        data.expected_grid("nope")


def test_a_run_with_fewer_evaluations_than_its_sweep_is_named(frame: pd.DataFrame) -> None:
    """A complete run cut short (or made with a smaller budget) must not lend an early evaluation
    as its final return."""
    grid = data.expected_grid("ablation_terms", None)
    sweep = frame[frame["sweep"] == "ablation_terms"]
    short = ((sweep["variant"] == "full") & (sweep["seed"] == 2) & (sweep["iteration"] > ITERS[1]))
    missing = data.check_runs(sweep[~short], grid)
    assert [(m.name, m.reason) for m in missing] == [
        ("ablation_terms/slide/PushEnv-A/full/seed2",
         f"2 evaluations where other runs of the sweep have {len(ITERS)}")]
    assert data.check_runs(sweep, grid) == []


def test_compute_used_sums_status_seconds(tmp_path: Path, frame: pd.DataFrame) -> None:
    root = synthetic.write_tree(frame[frame["sweep"] == "ablation_entropy"], tmp_path / "results", seconds=90)
    used = data.compute_used(root)
    assert list(used["sweep"]) == ["ablation_entropy"]
    assert used["runs"].iloc[0] == 25 and used["complete"].iloc[0] == 25
    assert used["seconds"].iloc[0] == pytest.approx(25 * 90)
    assert json.loads(used["budget"].iloc[0])["target_iters"] == 200
    section = report.compute_section(used, report.scale_budgets())
    assert "smoke" in section and "0.62" in section           # 2250 s = 0.62 h at the smoke budget


def test_figures_do_not_import_methods() -> None:
    folder = Path(data.__file__).parent
    for path in folder.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.startswith("slidebench.methods") for n in names), path
    # nor through what they import: the sweep files are read by slidebench.sweep.spec, whose
    # package leaves the runner (hydra, torch, the methods) unimported until it is used
    code = ("import sys, slidebench.figures.data; print(sorted(m for m in "
            "('slidebench.methods', 'slidebench.sweep.plan', 'hydra') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --------------------------------------------------------------------------------------------
# Command line


def test_dispatcher_refuses_an_unknown_or_absent_command(capsys: pytest.CaptureFixture[str]) -> None:
    """(Its --help: tests/test_cli.py.)"""
    for argv in (["nope"], []):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(argv)
        assert exit_info.value.code == 2
        assert capsys.readouterr().err.startswith("usage: python -m slidebench.figures ")
    assert set(cli.ALL) <= set(cli.COMMANDS) and "fig5" in cli.COMMANDS


def test_all_commands_from_the_loader(tmp_path: Path, frame: pd.DataFrame, oracle: pd.DataFrame,
                                      monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """`all` end to end, the loader standing in for slidebench.results (data contract only)."""
    results, out = tmp_path / "results", tmp_path / "paper"
    results.mkdir()
    oracle.reset_index().to_csv(results / data.ORACLE_FILE, index=False)
    monkeypatch.setattr(data, "load_results", lambda root: data.check_columns(frame))
    args = ["--results", str(results), "--out", str(out), "--sweeps", str(tmp_path / "none")]
    assert cli.main(["all", *args]) == 0
    for name in ("fig6", "fig7", "profile"):
        _built([out / f"{name}.png", out / f"{name}.pdf"], name)
    stats_csv = pd.read_csv(out / "stats.csv")
    assert set(stats_csv["table"]) == {"aggregate", "probability_of_improvement"}
    text = (out / "REPORT.md").read_text()
    assert text.count("**reproduced**") == 6
    monkeypatch.setattr(data, "load_results", lambda root: _drop(frame, "comparison", "slide", "PushEnv-A",
                                                                 "default", 2))
    capsys.readouterr()
    assert cli.main(["fig6", *args]) == 1
    assert "comparison/slide/PushEnv-A/default/seed2" in capsys.readouterr().err


def test_through_the_results_loader(tmp_path: Path, oracle: pd.DataFrame) -> None:
    small = synthetic.synthetic_frame(iterations=ITERS, sweeps=("comparison",))
    root = synthetic.write_tree(small, tmp_path / "results")
    oracle.reset_index().to_csv(root / data.ORACLE_FILE, index=False)
    loaded = data.load_results(root)
    assert len(loaded) == len(small)
    args = ["--results", str(root), "--out", str(tmp_path / "paper"), "--sweeps", str(tmp_path / "none")]
    assert cli.main(["fig6", *args]) == 0
    _built([tmp_path / "paper" / "fig6.png", tmp_path / "paper" / "fig6.pdf"], "fig6")


# --------------------------------------------------------------------------------------------
# Verdict rules on crafted intervals

UP, DOWN, ZERO = Interval(0.5, 0.2, 0.8), Interval(-0.5, -0.8, -0.2), Interval(0.0, -0.3, 0.3)


def test_claim1_rule() -> None:
    assert claims.verdict_beats_all({("A", "sac"): UP, ("B", "sac"): UP})[0] == Verdict.REPRODUCED
    v, why = claims.verdict_beats_all({("A", "sac"): UP, ("B", "hrl"): DOWN})
    assert v == Verdict.NOT_REPRODUCED and "B vs hrl" in why
    assert claims.verdict_beats_all({("A", "sac"): UP, ("B", "hrl"): ZERO})[0] == Verdict.INCONCLUSIVE
    assert claims.verdict_beats_all({})[0] == Verdict.INCONCLUSIVE


def test_claim2_rule() -> None:
    near, far, edge = Interval(0.05, 0.0, 0.1), Interval(0.5, 0.4, 0.6), Interval(0.25, 0.1, 0.4)
    single = ("P-B",)
    assert claims.verdict_sac_single_mode({"P-A": far, "P-B": near}, single)[0] == Verdict.REPRODUCED
    v, why = claims.verdict_sac_single_mode({"P-A": near, "P-B": near}, single)
    assert v == Verdict.NOT_REPRODUCED and "P-A (competitive)" in why
    assert claims.verdict_sac_single_mode({"P-A": far, "P-B": far}, single)[0] == Verdict.NOT_REPRODUCED
    assert claims.verdict_sac_single_mode({"P-A": edge, "P-B": near}, single)[0] == Verdict.INCONCLUSIVE
    assert claims.verdict_sac_single_mode({"P-B": near}, single)[0] == Verdict.INCONCLUSIVE


def test_claim3_rule() -> None:
    below, above = Interval(-0.1, -0.2, 0.05), Interval(0.3, 0.2, 0.4)
    assert claims.verdict_no_better({"DIAYN": below, "DADS": DOWN})[0] == Verdict.REPRODUCED
    assert claims.verdict_no_better({"DIAYN": below, "DADS": above})[0] == Verdict.NOT_REPRODUCED
    assert claims.verdict_no_better({"DIAYN": below, "DADS": ZERO})[0] == Verdict.INCONCLUSIVE


def test_claim4_rule() -> None:
    costs = {"no_inter": UP, "no_intra": Interval(0.9, 0.7, 1.1), "no_feas": UP}
    excess = {"no_inter": UP, "no_feas": UP}
    assert claims.verdict_terms(costs, excess)[0] == Verdict.REPRODUCED
    assert claims.verdict_terms({**costs, "no_feas": DOWN}, excess)[0] == Verdict.NOT_REPRODUCED
    v, why = claims.verdict_terms(costs, {**excess, "no_inter": DOWN})
    assert v == Verdict.NOT_REPRODUCED and "no_inter" in why
    assert claims.verdict_terms({**costs, "no_inter": ZERO}, excess)[0] == Verdict.INCONCLUSIVE
    assert claims.verdict_terms(costs, {**excess, "no_feas": ZERO})[0] == Verdict.INCONCLUSIVE


def test_claim5_6_rule() -> None:
    grid = ["K1", "K4", "K16", "K64", "K256"]
    near, edges = ["K16", "K256"], ["K1", "K256"]
    means = dict(zip(grid, [0.1, 0.3, 0.6, 0.8, 0.5], strict=True))
    vs = {"K1": UP, "K4": UP, "K16": ZERO, "K256": UP}
    assert claims.verdict_optimum(means, vs, "K64", near, edges)[0] == Verdict.REPRODUCED
    # a best neighbour is fine as long as both ends lose to the paper's value
    assert claims.verdict_optimum({**means, "K16": 0.85}, vs, "K64", near, edges)[0] == Verdict.REPRODUCED
    v, why = claims.verdict_optimum({**means, "K4": 0.9}, {**vs, "K4": DOWN}, "K64", near, edges)
    assert v == Verdict.NOT_REPRODUCED and "K4" in why
    assert claims.verdict_optimum(means, {**vs, "K256": ZERO}, "K64", near, edges)[0] == Verdict.INCONCLUSIVE
    assert claims.verdict_optimum({"K64": 0.5}, {}, "K64", near, edges)[0] == Verdict.INCONCLUSIVE
    # all variants level (e.g. every run at the floor): the tie is named, no single "best"
    flat = dict.fromkeys(means, 0.0)
    v, why = claims.verdict_optimum(flat, dict.fromkeys(vs, ZERO), "K64", near, edges)
    assert v == Verdict.INCONCLUSIVE and "tied" in why and all(k in why for k in flat)


def test_a_difference_must_be_significant_and_large_enough() -> None:
    tiny = Interval(2e-17, 1e-17, 3e-17)         # float residue: its CI excludes 0
    assert claims.better(UP) and claims.worse(DOWN)
    assert not claims.better(tiny) and not claims.worse(Interval(-2e-17, -3e-17, -1e-17))
    assert not claims.better(Interval(0.04, 0.01, 0.07))      # significant, below MIN_EFFECT
    v, why = claims.verdict_beats_all({("A", "sac"): tiny, ("B", "sac"): UP})
    assert v == Verdict.INCONCLUSIVE and "A vs sac" in why
    assert claims.verdict_terms({"no_inter": tiny}, {})[0] == Verdict.INCONCLUSIVE


# --------------------------------------------------------------------------------------------
# Verdicts end to end on crafted results


def _verdicts(frame: pd.DataFrame, oracle: pd.DataFrame, tmp_path: Path) -> dict[int, Verdict]:
    final, _ = summary.final_scores(frame, oracle, pd.concat(
        [data.expected_grid(s, None) for s in data.SWEEPS], ignore_index=True), allow_missing=True)
    return {c.number: c.verdict for c in claims.assess(final, **REPS)}


def test_paper_like_results_reproduce_every_claim(tmp_path: Path, frame: pd.DataFrame,
                                                  oracle: pd.DataFrame) -> None:
    assert set(_verdicts(frame, oracle, tmp_path).values()) == {Verdict.REPRODUCED}


def test_contrary_results_are_not_reproduced(tmp_path: Path, oracle: pd.DataFrame) -> None:
    levels = {"slide": 0.2, "sac": 0.6, "hrl": 0.2, "diayn": 0.6, "dads": 0.2, "uniform": 0.3}
    variants = {**synthetic.PAPER_LIKE_VARIANTS, "no_feasibility": 0.95, "K1": 0.95, "H3": 0.3}
    contrary = synthetic.synthetic_frame(iterations=ITERS, method_levels=levels, sac_single_mode=0.6,
                                         variant_levels=variants)
    v = _verdicts(contrary, oracle, tmp_path)
    assert v == {1: Verdict.NOT_REPRODUCED, 2: Verdict.NOT_REPRODUCED, 3: Verdict.NOT_REPRODUCED,
                 4: Verdict.NOT_REPRODUCED, 5: Verdict.NOT_REPRODUCED, 6: Verdict.NOT_REPRODUCED}


def test_indistinguishable_results_are_inconclusive(tmp_path: Path, oracle: pd.DataFrame) -> None:
    flat = synthetic.synthetic_frame(iterations=ITERS, method_levels=dict.fromkeys(data.METHODS, 0.5),
                                     sac_single_mode=0.5, noise=0.0,
                                     variant_levels=dict.fromkeys(synthetic.PAPER_LIKE_VARIANTS, 0.5))
    v = _verdicts(flat, oracle, tmp_path)
    assert v[1] == v[4] == v[5] == v[6] == Verdict.INCONCLUSIVE
    assert v[3] == Verdict.REPRODUCED            # DIAYN/DADS equal to HRL: "no better" holds
    assert v[2] == Verdict.NOT_REPRODUCED        # SAC competitive on the multi-mode targets too


def test_results_where_nothing_learned_make_every_claim_inconclusive(tmp_path: Path,
                                                                     oracle: pd.DataFrame) -> None:
    """At the floor the rules alone would still call claims 2 and 3 (every gap is 0); the report
    must not: nothing learned, so nothing about the paper's orderings was tested."""
    zero = synthetic.synthetic_frame(iterations=ITERS, method_levels=dict.fromkeys(data.METHODS, 0.0),
                                     sac_single_mode=0.0, noise=0.0,
                                     variant_levels=dict.fromkeys(synthetic.PAPER_LIKE_VARIANTS, 0.0))
    final, _ = summary.final_scores(zero, oracle, pd.concat(
        [data.expected_grid(s, None) for s in data.SWEEPS], ignore_index=True))
    found = claims.assess(final, **REPS)
    assert {c.verdict for c in found} == {Verdict.INCONCLUSIVE}
    by_number = {c.number: c.why for c in found}
    assert "nothing has learned (the rule alone would say reproduced" in by_number[3]
    assert "the rule alone would say not reproduced" in by_number[2]


def test_a_claim_resting_on_part_of_its_targets_is_inconclusive(tmp_path: Path, frame: pd.DataFrame,
                                                                oracle: pd.DataFrame) -> None:
    two = frame[(frame["sweep"] != "comparison") | frame["task"].isin(["PushEnv-A", "PushEnv-B"])]
    with pytest.warns(UserWarning, match="comparison"):
        v = _verdicts(two, oracle, tmp_path)
    assert v[1] == v[2] == v[3] == Verdict.INCONCLUSIVE
    assert v[4] == v[5] == v[6] == Verdict.REPRODUCED


def test_absent_sweeps_make_their_claims_inconclusive(tmp_path: Path, frame: pd.DataFrame,
                                                      oracle: pd.DataFrame) -> None:
    only = frame[frame["sweep"] == "comparison"]
    with pytest.warns(UserWarning, match="ablation_terms"):
        v = _verdicts(only, oracle, tmp_path)
    assert v[1] == Verdict.REPRODUCED and v[4] == v[5] == v[6] == Verdict.INCONCLUSIVE
    with pytest.raises(MissingRunsError, match=r"ablation_entropy: not run \(all 25 runs missing\)"):
        report.build(only, oracle, tmp_path, sweeps_dir=None)
    partial = _drop(frame, "ablation_skills", "slide", "PushEnv-A", "K4", 1)
    partial = _drop(partial[partial["sweep"] != "ablation_entropy"], "ablation_skills", "slide", "PushEnv-A",
                    "K4", 3)
    with pytest.warns(UserWarning):
        text = report.build(partial, oracle, tmp_path, sweeps_dir=None, allow_missing=True, **REPS)
    assert "- `ablation_entropy: not run (all 25 runs missing)`" in text
    assert "- `ablation_skills/slide/PushEnv-A/K4/seed{1,3} (no results)`" in text


def test_learning_section_counts_runs_past_the_threshold() -> None:
    final = pd.DataFrame({"sweep": ["comparison"] * 4, "method": ["slide", "slide", "sac", "sac"],
                          "normalised_return": [0.5, 0.05, 0.0, 0.1]})
    text = report.learning_section(final, threshold=0.1)
    assert "2 of 4 complete runs do." in text and "Nothing has learned" not in text
    assert "| comparison | SLIDE (ours) | 1/2 | 0.500 | 0.275 |" in text
    assert "| comparison | SAC | 1/2 | 0.100 | 0.050 |" in text
    floor = report.learning_section(final.assign(normalised_return=0.0))
    assert "0 of 4 complete runs do. Nothing has learned at this scale" in floor


def test_report_text_has_every_section(tmp_path: Path, frame: pd.DataFrame, oracle: pd.DataFrame) -> None:
    root = synthetic.write_tree(frame[frame["sweep"] == "ablation_terms"], tmp_path / "results", seconds=30)
    text = report.build(frame, oracle, root, sweeps_dir=None, **REPS)
    for heading in ("## Verdicts", "## Scale and compute used", "## Did anything learn at this scale?",
                    "## Claims", "## Aggregate statistics",
                    "## How our setup differs from the paper", "## Decision rules and statistics"):
        assert heading in text
    for n in range(1, 7):
        assert f"### {n}. " in text
    for word in ("PyBullet", "MuJoCo", "primitive geoms", "pretrain_iters=500,000", "ablation_terms"):
        assert word in text
    assert text == report.build(frame, oracle, root, sweeps_dir=None, **REPS)     # reproducible
    assert claims.RULES in text                               # the rules, verbatim
    assert np.isfinite(float(text.split("Total: ")[1].split(" ")[0]))


def test_curves_draws_any_results_directory_without_touching_paper(tmp_path: Path) -> None:
    """A user's own sweep (here one sweep, two variants, two tasks) gets one panel per task and
    one line per method and variant, written into the results directory itself by default; a
    sweep's own folder reads the same."""
    from slidebench.figures import curves
    from slidebench.figures.__main__ import main as fig_main

    small = synthetic.synthetic_frame(iterations=ITERS, sweeps=("ablation_entropy",))
    root = synthetic.write_tree(small, tmp_path / "mine")
    assert fig_main(["curves", str(root)]) == 0
    assert sorted(p.name for p in root.glob("curves.*")) == ["curves.pdf", "curves.png"]
    assert fig_main(["curves", str(root / "ablation_entropy"), "--out", str(tmp_path / "o")]) == 0
    _built(sorted((tmp_path / "o").glob("curves.*")), "curves")
    frame = data.load_results(root)
    lines = {curves.label(m, v) for m, v in zip(frame["method"], frame["variant"], strict=True)}
    assert len(lines) == frame.groupby(["method", "variant"]).ngroups > 1
    with pytest.raises(SystemExit) as exit_info:
        fig_main(["curves", str(tmp_path / "nothing")])
    assert exit_info.value.code == 2


def test_a_malformed_sweep_file_is_one_error_naming_the_key(
        tmp_path: Path, frame: pd.DataFrame, capsys: pytest.CaptureFixture[str]) -> None:
    # The figures' grid is the sweep files'; a broken one stops the figure with the sweep's own
    # message and exit 2 (bad input), not a traceback.
    synthetic.write_tree(frame, tmp_path / "results")
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    (sweeps / "comparison.yaml").write_text("methods: 3\ntasks: [PushEnv-A]\nseeds: [0]\n")
    code = cli.main(["fig6", "--results", str(tmp_path / "results"), "--sweeps", str(sweeps),
                         "--out", str(tmp_path / "out")])
    assert code == 2
    assert "fig6: error: methods: expected a non-empty list" in capsys.readouterr().err
