"""`env_fingerprint`: which env code and task specs a result was made with.

A hash of the task families' code (slidebench/envs/*.py) and their specs (tasks/*.yaml), read as
bytes with nothing imported. The oracle table carries it (a figure warns when it is stale), and a
run's status.json does (a partial run made under other env code is not resumed: its checkpoint's
replay and networks come from other physics). Any edit of those files changes it, comments too:
it says "maybe different", and a person decides (`resume_across_env=true`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def env_fingerprint() -> str:
    """A short hash of slidebench/envs/*.py and tasks/*.yaml."""
    package = Path(__file__).resolve().parents[1]
    files = sorted((package / "envs").glob("*.py")) + sorted((package.parent / "tasks").glob("*.yaml"))
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:12]
