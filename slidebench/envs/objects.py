"""Movable objects: three categories with their shapes and physical properties, in fixed slots.

Every task has the same three object slots so that the compiled model, and with it the observation
spec, never changes with the number of objects. A slot's category and size are applied to the
compiled model in place at reset (`reshape`), which costs a fraction of a millisecond instead of
composer's ~10 ms MJCF recompile (tests check that the edit equals a fresh compile).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import composer, mjcf

CATEGORIES = ("can", "box", "dish")
# Destination colours of the paper's figures: cans red, boxes green, dishware blue.
CATEGORY_RGBA = {"can": (0.85, 0.2, 0.2, 1.0), "box": (0.2, 0.7, 0.25, 1.0),
                 "dish": (0.2, 0.35, 0.85, 1.0)}


@dataclass(frozen=True)
class Category:
    """Shape and material of an object category; `size` is the footprint half-width in metres."""

    name: str
    geom_type: int
    radius_scale: float        # footprint half-width (or radius) / size
    half_height_scale: float   # half height / size
    density: float             # kg / m^3
    friction: float            # sliding friction coefficient against the table

    def half_extents(self, size: float) -> np.ndarray:
        """MuJoCo geom_size for this category at `size` (box: 3 half-sizes; cylinder: r, h/2)."""
        r, h = self.radius_scale * size, self.half_height_scale * size
        if self.geom_type == mujoco.mjtGeom.mjGEOM_BOX:
            return np.array([r, r, h])
        return np.array([r, h, 0.0])

    def half_height(self, size: float) -> float:
        return self.half_height_scale * size

    def footprint_radius(self, size: float) -> float:
        """Radius of a circle enclosing the footprint (boxes: the half-diagonal)."""
        r = self.radius_scale * size
        return float(r * np.sqrt(2.0)) if self.geom_type == mujoco.mjtGeom.mjGEOM_BOX else r


# Our choices (paper: "3 categories including cans, boxes, and dishware" with category-specific
# shapes and physical properties): an upright cylinder, a cube, a flat disc. A can's
# friction stays below radius / half-height so that a pushed can slides instead of tipping over.
# Densities: a full 355 ml drink can is ~0.37 kg in 6.6 x 12.2 cm, ~900 kg/m^3 (500 before issue
# 14: a can that light was lifted by the pushing fingertip, 41 -> 21 ms of airborne time per
# PushEnv-A oracle episode at 900); boxes (cardboard packaging with contents) 400 and dishes
# (stoneware, solid discs here) 900 are our choices.
CATEGORY_SPECS = {
    "can": Category("can", mujoco.mjtGeom.mjGEOM_CYLINDER, 1.0, 1.0, 900.0, 0.5),
    "box": Category("box", mujoco.mjtGeom.mjGEOM_BOX, 1.0, 1.0, 400.0, 0.9),
    "dish": Category("dish", mujoco.mjtGeom.mjGEOM_CYLINDER, 1.3, 0.5, 900.0, 0.5),
}
# Our choice: near-hard 10 ms contacts (chosen as the stiffest MuJoCo honoured at the 5 ms step
# of issue 14: it silently raises any time constant below 2 x timestep; kept at the 2.5 ms step,
# where strikes converge to the 1 ms physics, tabletop.Motion). Every colliding geom of the scene
# (objects, gripper, table, racks) uses these, so each pair's mix is the same.
CONTACT_SOLREF = (0.01, 1.0)
# Our choice: near-hard contacts. MuJoCo's contact softness R = (1 - d) / d x (the pair's inverse
# mass), so with the default d = 0.95 a light object squeezed between the heavy arm and the table
# yields in proportion to the force on it (a 25 g can sank 31 mm); d = 0.999 is 50x stiffer
# against the same force. Issue 14, measured with tests/test_contacts.py.
CONTACT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
PARK_Z = -2.0      # hidden (empty-slot) objects float here, gravity-compensated, without contacts


def shape_properties(gtype: int, size: np.ndarray, density: float
                     ) -> tuple[float, np.ndarray, np.ndarray, float]:
    """Mass, principal inertia, local AABB half-sizes and bounding radius of a box or cylinder."""
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        a, b, c = size
        mass = density * 8.0 * a * b * c
        inertia = mass / 3.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        return mass, inertia, np.array([a, b, c]), float(np.sqrt(a * a + b * b + c * c))
    r, h = size[0], size[1]
    mass = density * np.pi * r * r * 2.0 * h
    ixx = mass * (3.0 * r * r + 4.0 * h * h) / 12.0
    inertia = np.array([ixx, ixx, 0.5 * mass * r * r])
    return mass, inertia, np.array([r, r, h]), float(np.sqrt(r * r + h * h))


class ObjectSlot(composer.Entity):
    """One movable object slot: a body with a single geom whose shape is set per episode."""

    def _build(self, name: str) -> None:
        self._mjcf_root = mjcf.RootElement(model=name)
        self._body = self._mjcf_root.worldbody.add("body", name="body")
        spec = CATEGORY_SPECS["box"]
        self._geom = self._body.add(
            "geom", name="geom", type="box", size=spec.half_extents(0.03), density=spec.density,
            friction=(spec.friction, 0.005, 0.002), condim=6, rgba=(0.5, 0.5, 0.5, 1.0),
            solref=CONTACT_SOLREF, solimp=CONTACT_SOLIMP)

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def geom(self) -> mjcf.Element:
        return self._geom

    @property
    def body(self) -> mjcf.Element:
        return self._body


def reshape(model: mujoco.MjModel, geom_id: int, category: str | None, size: float) -> None:
    """Give a slot's geom a category's shape and material in place (None hides the slot).

    Updates every compiled field that depends on the shape so the model equals a fresh compile:
    geom type/size/AABB/bounding radius/friction/colour, the body's mass and inertia, and the
    body's bounding-volume leaf. Call `finalize_edits` once after all edits of a reset.
    """
    body_id = model.geom_bodyid[geom_id]
    spec = CATEGORY_SPECS[category if category is not None else "box"]
    gtype = spec.geom_type
    gsize = spec.half_extents(size)
    mass, inertia, aabb, rbound = shape_properties(gtype, gsize, spec.density)
    model.geom_type[geom_id] = gtype
    model.geom_size[geom_id] = gsize
    model.geom_aabb[geom_id] = (0.0, 0.0, 0.0, *aabb)
    model.geom_rbound[geom_id] = rbound
    model.geom_friction[geom_id, 0] = spec.friction
    model.body_mass[body_id] = mass
    model.body_inertia[body_id] = inertia
    model.bvh_aabb[model.body_bvhadr[body_id]] = (0.0, 0.0, 0.0, *aabb)
    visible = category is not None
    model.geom_contype[geom_id] = int(visible)
    model.geom_conaffinity[geom_id] = int(visible)
    model.geom_rgba[geom_id] = CATEGORY_RGBA[category] if category is not None else (0.0, 0.0, 0.0, 0.0)
    model.body_gravcomp[body_id] = 0.0 if visible else 1.0


def finalize_edits(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Recompute what a compile derives from masses (invweights, subtree masses, `model.stat`,
    whose mean inertia scales the solver tolerance). Overwrites `data`'s state: call before the
    episode's initial state is set."""
    mujoco.mj_setConst(model, data)
    # mj_setConst leaves model.stat as compiled; the compiler's meaninertia is the mean diagonal
    # of the mass matrix at qpos0, and it scales the solver's tolerance.
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_makeM(model, data)
    model.stat.meaninertia = float(np.mean(data.M[model.M_rowadr + model.M_rownnz - 1]))
