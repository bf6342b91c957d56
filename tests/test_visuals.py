"""The scene looks like a Sawyer at a table (issue 14, item 8) without changing the physics.

Before: a capsule arm with no pedestal on a legless table. Now: Rethink's Sawyer meshes (via
Meta-World, MIT, decimated; slidebench/envs/assets/sawyer/ORIGIN.md) on every link, a pedestal,
table legs; all visual only, so the collision geometry and the robot's masses are unchanged.
"""

from __future__ import annotations

import mujoco
import numpy as np

import slidebench
from slidebench.envs.robot import MESH_DIR


def test_sawyer_meshes_pedestal_and_table_legs_are_visual_only() -> None:
    env = slidebench.make_env("PushEnv", seed=0)
    env.reset()
    m = env.physics.model.ptr
    meshes = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    names = {m.geom(g).name.split("/")[-1] for g in meshes}
    assert {"pedestal_mesh", "base_mesh", "head_mesh", *(f"l{k}_mesh" for k in range(7))} <= names
    legs = [g for g in range(m.ngeom) if m.geom(g).name.startswith("table_leg")]
    assert len(legs) == 4
    for g in [*meshes, *legs]:
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, m.geom(g).name
        assert m.geom_group[g] == 1, m.geom(g).name          # drawn by default
    # Massless meshes: each arm body weighs what its URDF link does (the hidden capsules' mass).
    arm = [m.body(f"sawyer/right_l{k}").id for k in range(7)]
    np.testing.assert_allclose(m.body_mass[arm],
                               [5.3213, 4.505, 1.745, 2.5097, 1.1136, 1.5625, 0.3292])


def test_vendored_meshes_carry_their_licence_and_origin() -> None:
    assert (MESH_DIR / "LICENSE").read_text().startswith("MIT License")
    assert "metaworld-3.1.1" in (MESH_DIR / "ORIGIN.md").read_text()
    assert sum(p.stat().st_size for p in MESH_DIR.glob("*.stl")) < 1_500_000   # decimated
