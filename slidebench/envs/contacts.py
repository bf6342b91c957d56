"""Explicit contact pairs for the movable objects, with softer damping of their friction.

Why (issue 14, item 2; measured with tests/test_pushing.py): with MuJoCo's soft contacts a
frictional row's reference acceleration is -b x its sliding velocity, where b = 2 / (dmax x time
constant) comes from the contact's solref. At the near-hard 10 ms contacts the arm needs
(objects.CONTACT_SOLREF) b is ~200/s, so a sliding object's friction asks for ~200 m/s^2 of
deceleration per m/s; the friction cone caps the tangential force at mu x the normal force and the
solver meets the rest of that demand by inflating the normal force: a settled box sent sliding at
1 m/s on a flat table jumped 12.6 mm and left every contact for 100 ms (cans and dishes 8.7 mm),
the same with elliptic or pyramidal cones, any impratio, condim 3 or 6 and noslip. The same
happens between a finger pad and the object it pushes, which is how pushed objects outran the
fingertip. MuJoCo gives the frictional rows their own solref only on explicit `<pair>`s
(`solreffriction`), so every pair an object can touch is listed here with a 30 ms friction time
constant, while the normal rows keep the near-hard contacts that bound penetration
(tests/test_contacts.py). Our choice: at the 2.5 ms physics step (tabletop.Motion) it leaves
slides of every category at 0.5 and 1 m/s within 3% of the Coulomb distance v^2 / (2 mu g) and
lifts a 1 m/s slide at most 0.53 mm; 50 ms (chosen at the 5 ms step, where a 1 m/s slide stayed
within 1%) let a box's 0.5 m/s slide run 16% long at 2.5 ms, as friction turns viscous below
mu g / b; 20 ms lifts 1 mm (at 10 ms friction rows, a 1 m/s slide jumped 12.6 mm).

An explicit pair replaces the dynamic one of the same two geoms, and MuJoCo does not fill a pair's
parameters from its geoms, so they are mixed here by MuJoCo's own rule (the higher `priority`
geom decides; equal priorities take the larger condim and the element-wise larger friction). The
objects' friction changes with their category at reset: `refresh` rewrites the mix in place.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from slidebench.envs import objects as objs

# Our choice (see the module docstring): the friction rows' time constant of every object pair.
FRICTION_SOLREF = (0.03, 1.0)
# Our choice for PushEnv, whose hand only pushes (robot.py's pusher): its fingertip pairs'
# friction rows at 30 ms (the normal rows stay near-hard). With the impedance-controlled hand
# (robot.py; measured over 40 oracle episodes per target, per 5 ms step): at 10 ms a PushEnv-A box
# was flicked off at 1.52 m/s, at 30 ms no object exceeds 0.70 m/s on any PushEnv target or the
# family. A compliant 20 ms normal row as well (kept before, against the old chunked weld target's
# surges) is no longer needed and let an object squeezed against the pad sink 6.4 mm
# (tests/test_contacts.py's policies, 20 episodes each; 3.5 mm near-hard).
FINGERTIP_FRICTION_SOLREF = (0.03, 1.0)
_DEFAULT_FRICTION = (1.0, 0.005, 0.0001)     # MuJoCo's geom default


def geom_attributes(geom: mjcf.Element) -> tuple[int, int, np.ndarray]:
    """A geom's (priority, condim, friction) as the compiler will see them."""
    friction = np.asarray(geom.friction if geom.friction is not None else _DEFAULT_FRICTION,
                          dtype=float)
    return (int(geom.priority or 0), int(geom.condim or 3), friction)


def mix(priority1: int, condim1: int, friction1: np.ndarray, priority2: int, condim2: int,
        friction2: np.ndarray) -> tuple[int, np.ndarray]:
    """A pair's condim and 5-element friction (slide, slide, spin, roll, roll) from its two geoms,
    by MuJoCo's rule for dynamic contacts."""
    if priority1 != priority2:
        condim, friction = (condim1, friction1) if priority1 > priority2 else (condim2, friction2)
    else:
        condim, friction = max(condim1, condim2), np.maximum(friction1, friction2)
    return condim, np.array([friction[0], friction[0], friction[1], friction[2], friction[2]])


def add_object_pairs(root: mjcf.RootElement, objects: list[mjcf.Element],
                     others: list[mjcf.Element], fingertips: list[mjcf.Element],
                     fingertip_solref: tuple[float, float],
                     fingertip_friction_solref: tuple[float, float]) -> None:
    """One explicit pair per object and each geom it may touch (`others`, and the other objects);
    pairs with a geom in `fingertips` (the gripper's) take the family's fingertip solrefs.

    The floor is left out: hidden slots are parked below it (objects.PARK_Z) and an explicit pair
    ignores contype, so a floor pair would push them up through the plane.
    """
    soft = {id(g) for g in fingertips}
    partners = [(a, b) for k, a in enumerate(objects) for b in [*objects[k + 1:], *others]]
    for a, b in partners:
        condim, friction = mix(*geom_attributes(a), *geom_attributes(b))
        root.contact.add("pair", geom1=a, geom2=b, condim=condim, friction=friction,
                         solref=fingertip_solref if id(b) in soft else objs.CONTACT_SOLREF,
                         solimp=objs.CONTACT_SOLIMP,
                         solreffriction=fingertip_friction_solref if id(b) in soft
                         else FRICTION_SOLREF)


def refresh(model: mujoco.MjModel) -> None:
    """Re-mix every pair's friction from the compiled geoms' frictions, vectorised (after
    `objects.reshape` changed an object's category; condim never changes with it)."""
    g1, g2 = model.pair_geom1, model.pair_geom2
    p1, p2 = model.geom_priority[g1][:, None], model.geom_priority[g2][:, None]
    f1, f2 = model.geom_friction[g1], model.geom_friction[g2]
    friction = np.where(p1 > p2, f1, np.where(p2 > p1, f2, np.maximum(f1, f2)))
    model.pair_friction[:] = friction[:, [0, 0, 1, 2, 2]]
