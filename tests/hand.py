"""Driving the hand's controller directly, for tests that script the physics below the task."""

from __future__ import annotations

import mujoco
import numpy as np


def hand_set_point(m: mujoco.MjModel, d: mujoco.MjData, offset: np.ndarray) -> None:
    """Hold the hand controller's set point at `offset` (m) from the fingertip's home, with no
    motion command (the task's `before_chunk` would move it)."""
    for k, axis in enumerate("xyz"):
        actuator = m.actuator(f"sawyer/hand_{axis}_act").id
        d.act[m.actuator_actadr[actuator]] = offset[k]
        d.ctrl[actuator] = 0.0
