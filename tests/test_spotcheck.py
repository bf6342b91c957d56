"""The paper-budget spot check's report section: what ran, and the claims against one seed."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import synthetic_results as synthetic

from slidebench.figures import data, spotcheck

ORACLE = {"PushEnv-A": 2.0, "PushEnv-B": 1.0}


def _tree(tmp_path: Path, finals: dict[tuple[str, str], float], state: str = "complete") -> Path:
    rows = [{"sweep": "spotcheck", "method": m, "task": t, "variant": "default", "seed": 0,
             "iteration": it, "average_return": value * it / 30, "std_return": 0.1, "status": state}
            for (m, t), value in finals.items() for it in (10, 20, 30)]
    synthetic.write_tree(pd.DataFrame(rows, columns=list(data.COLUMNS)), tmp_path / "paper",
                         seconds=7200)
    return tmp_path / "paper" / "spotcheck"


def test_no_runs_no_section(tmp_path: Path) -> None:
    assert spotcheck.section(tmp_path / "paper" / "spotcheck", ORACLE) == ""


def test_the_claims_against_one_seed(tmp_path: Path) -> None:
    finals = {("slide", "PushEnv-A"): 1.2, ("sac", "PushEnv-A"): 0.4, ("hrl", "PushEnv-A"): 0.3,
              ("uniform", "PushEnv-A"): 0.9, ("slide", "PushEnv-B"): 0.9, ("sac", "PushEnv-B"): 0.85}
    text = spotcheck.section(_tree(tmp_path, finals), ORACLE)
    assert "| slide | PushEnv-A | target stage | complete | 30 | 200 | 2.0 |" in text
    assert "12.0 h of one core" in text
    # final return = mean of the last 3 evaluations: 2/3 of the value given above
    # ties: within 0.1 x 2.0 = 0.2; SLIDE - uniform = 0.2 is not a tie
    assert ("SLIDE 0.800, sac 0.267 (SLIDE ahead), hrl 0.200 (SLIDE ahead), uniform 0.600 (SLIDE "
            "ahead); tied: within 0.1 of the oracle's return 2.00: holds for this seed") in text
    # the curves rise linearly: every run's best round is its last
    assert "slide 1.200 at 30, sac 0.400 at 30, hrl 0.300 at 30, uniform 0.900 at 30." in text
    # gaps: B (0.6 - 0.567) / 1 = 0.03 < 0.25 <= A (0.8 - 0.267) / 2 = 0.27
    assert "SLIDE - SAC = 0.03 and 0.27 of the oracle's return (competitive below 0.25): holds" in text
    assert text.count("one seed") >= 2


def test_a_baseline_ahead_or_a_missing_run_is_said_plainly(tmp_path: Path) -> None:
    finals = {("slide", "PushEnv-A"): 0.3, ("sac", "PushEnv-A"): 0.9, ("hrl", "PushEnv-A"): 0.1,
              ("uniform", "PushEnv-A"): 0.2, ("slide", "PushEnv-B"): 0.5}
    text = spotcheck.section(_tree(tmp_path, finals), ORACLE)
    assert "sac 0.600 (SLIDE behind)" in text and "not for this seed (behind sac)" in text
    # SLIDE - SAC on PushEnv-A = (0.2 - 0.6) / 2: SAC is not behind there, so PushEnv-B's
    # missing SAC run cannot save the claim
    assert ("SLIDE - SAC = -0.20 of the oracle's return on PushEnv-A (competitive below 0.25): "
            "does not hold for this seed, whatever the runs not made yet show (sac on PushEnv-B)"
            ) in text


def test_complete_runs_settle_a_claim_before_the_rest_are_made(tmp_path: Path) -> None:
    """With Uniform's run missing, SLIDE behind SAC already refutes "SLIDE beats every
    baseline"; SLIDE ahead of every complete one leaves it open, naming what is missing."""
    behind = {("slide", "PushEnv-A"): 0.1, ("sac", "PushEnv-A"): 0.9, ("hrl", "PushEnv-A"): 0.6}
    text = spotcheck.section(_tree(tmp_path / "behind", behind), ORACLE)
    assert ("SLIDE 0.067, sac 0.600 (SLIDE behind), hrl 0.400 (SLIDE behind); not run yet: "
            "uniform on PushEnv-A; tied: within 0.1 of the oracle's return 2.00: not for this seed "
            "(behind sac, hrl), whatever the runs not made yet show") in text
    assert "slide 0.100 at 30, sac 0.900 at 30, hrl 0.600 at 30." in text
    ahead = {("slide", "PushEnv-A"): 0.9, ("sac", "PushEnv-A"): 0.1}
    text = spotcheck.section(_tree(tmp_path / "ahead", ahead), ORACLE)
    assert ("sac 0.067 (SLIDE ahead); not run yet: hrl on PushEnv-A, uniform on PushEnv-A; "
            "tied: within 0.1 of the oracle's return 2.00: not decided until hrl on PushEnv-A, "
            "uniform on PushEnv-A are complete") in text
    # SLIDE - SAC on PushEnv-A = 0.27 of the oracle: that half holds, so PushEnv-B decides
    assert ("behind on the multi-mode PushEnv-A: not run yet (slide on PushEnv-B, sac on "
            "PushEnv-B).") in text


def test_a_tie_at_zero_is_not_a_win_and_a_collapsed_peak_shows(tmp_path: Path) -> None:
    """Every method near 0 must not read as SLIDE holding its claim; a baseline that peaked and
    collapsed keeps its peak in view."""
    finals = {(m, "PushEnv-A"): 0.0 for m in ("slide", "hrl", "uniform")}
    folder = _tree(tmp_path, {**finals, ("sac", "PushEnv-A"): 0.0})
    evals = folder / "sac" / "PushEnv-A" / "default" / "seed0" / "eval.csv"
    curve = pd.read_csv(evals)
    later = curve.assign(iteration=curve["iteration"] + 30)      # rounds at 40-60, after the peak
    curve.loc[curve["iteration"] == 10, "average_return"] = 1.5
    pd.concat([curve, later]).to_csv(evals, index=False)
    text = spotcheck.section(folder, ORACLE)
    assert "not shown for this seed (tied with sac, hrl, uniform)" in text
    assert "sac 1.500 at 10" in text


def test_unfinished_runs_are_listed_but_not_compared(tmp_path: Path) -> None:
    finals = {(m, "PushEnv-A"): 0.5 for m in ("slide", "sac", "hrl", "uniform")}
    text = spotcheck.section(_tree(tmp_path, finals, state="running"), ORACLE)
    assert "| sac | PushEnv-A | target stage | running | 30 | 200 | 2.0 |" in text
    assert "SLIDE beats the baselines on PushEnv-A: not run yet" in text


def test_superseded_spot_checks_are_listed_but_not_held_to_the_claims(tmp_path: Path) -> None:
    finals = {("slide", "PushEnv-A"): 1.2, ("sac", "PushEnv-A"): 0.4}
    old = _tree(tmp_path / "legacy", finals)
    current = tmp_path / "paper" / "spotcheck"
    text = spotcheck.section(current, ORACLE, superseded=[old])
    assert text.startswith("No spot-check run at the current code yet")
    assert f"### Superseded: `{old.as_posix()}`" in text
    assert "| slide | PushEnv-A | target stage | complete | 30 | 200 | 2.0 |" in text
    assert "claims against this one seed" not in text
    assert spotcheck.superseded_folders(old.parent) == [old]
    assert spotcheck.section(current, ORACLE, superseded=[tmp_path / "none"]) == ""


def test_pi_h_values_stand_beside_what_its_episodes_earned(tmp_path: Path) -> None:
    """A pi_h whose Q climbs to 3 while its episodes earn 0.1 shows both numbers and its peak; a
    flat method (no dqn/ metrics) has no row."""
    import json

    finals = {("uniform", "PushEnv-A"): 0.1, ("sac", "PushEnv-A"): 0.5}
    folder = _tree(tmp_path, finals)
    rows = []
    for it in range(1, 1001):
        rows.append({"phase": "target", "iteration": it, "dqn/q_mean": 3.0 * it / 1000,
                     "dqn/loss": 0.01, "dqn/return_bound": 9.0})
        if it % 20 == 0:
            rows.append({"phase": "target", "iteration": it, "return": 0.1})
    run = folder / "uniform" / "PushEnv-A" / "default" / "seed0"
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = spotcheck.health_lines(spotcheck.run_table(folder))
    value_rows = [line for line in lines if line.startswith("| uniform | PushEnv-A | 2.")]
    assert len(value_rows) == 1
    # last tenth: iterations 901-1000, mean Q 2.85; peak bin (991-1000) 2.99 at its mean iteration
    assert value_rows[0] == "| uniform | PushEnv-A | 2.85 | 2.99 at 996 | 0.1 | 9 |"
    assert not any(line.startswith("| sac | PushEnv-A | ") and "| 9 |" in line for line in lines)
