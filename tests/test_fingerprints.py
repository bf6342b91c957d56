"""Behaviour unchanged: each method's smoke runs hash as recorded (tests/fingerprints.py)."""

from __future__ import annotations

import json

import pytest
from fingerprints import METHODS, RECORD, TASKS, fingerprint, platform


def _recorded() -> dict[str, dict[str, dict[str, str]]]:
    saved = json.loads(RECORD.read_text())
    if platform() not in saved:
        pytest.skip(f"fingerprints were recorded on {sorted(saved)}, not on {platform()}: "
                    "float results are only comparable on the same platform")
    return saved[platform()]


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_smoke_runs_match_their_fingerprints(method: str) -> None:
    recorded = _recorded()
    assert method in recorded, f"no fingerprint for {method!r}: run python tests/fingerprints.py"
    for task in TASKS:
        assert fingerprint(method, task) == recorded[method][task], (
            f"{method} on {task}: eval.csv / metrics.jsonl changed. If the change is meant to "
            "alter behaviour, re-record with python tests/fingerprints.py and say so")
