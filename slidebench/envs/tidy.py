"""TidyEnv: put objects of each category on top of, or beneath, one of two racks.

Paper ("Experiment Setup"): 12 task parameters (object properties, a categorical destination per
category, the rack height); the robot can open and close its fingers (4-D action, the last in
[0, 1]); it observes the gripper position, the finger status and the objects; the reward is a sparse
1 when an object reaches its correct destination.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_control import mjcf

from slidebench.envs import objects as objs
from slidebench.envs.robot import FINGER_TRAVEL
from slidebench.envs.spec import Params, TaskSpace
from slidebench.envs.tabletop import (
    DEFAULT_MOTION,
    HIDDEN,
    N_SLOTS,
    WORKSPACE_FLOOR_Z,
    Motion,
    ParamsSource,
    TableArena,
    TabletopTask,
    Workspace,
)

RACK_Y = (0.26, -0.26)     # rack0 on the robot's left, rack1 on its right
RACK_X = 0.05
RACK_HALF_DEPTH = 0.07     # half-extent of a shelf along y
PLATE_HALF_THICKNESS = 0.006
LEG_HALF_WIDTH = 0.006


class TidyTask(TabletopTask):
    """TidyEnv as a composer task: 3-D end-effector targets plus finger closure."""

    family = "TidyEnv"
    actuated_fingers = True
    workspace = Workspace(low=(-0.3, -0.36, WORKSPACE_FLOOR_Z), high=(0.3, 0.36, 0.35))
    spawn_low = (-0.2, -0.12)
    spawn_high = (0.2, 0.12)

    def __init__(self, space: TaskSpace, params: ParamsSource, seed: int | None,
                 motion: Motion = DEFAULT_MOTION) -> None:
        self._rack_bodies: list[dict[str, mjcf.Element]] = []
        super().__init__(space, params, seed, motion)
        self._rewarded = np.zeros(N_SLOTS, dtype=bool)
        self._support = np.full(N_SLOTS, -1)
        self._pads = np.zeros(0, dtype=int)

    def _build_family(self, arena: TableArena) -> None:
        for k in range(2):
            parts = {}
            for part in ("plate", "leg0", "leg1"):
                body = arena.mjcf_model.worldbody.add("body", name=f"rack{k}_{part}")
                body.add("geom", name=f"rack{k}_{part}", type="box", size=(0.05, 0.05, 0.05),
                         rgba=(0.55, 0.45, 0.35, 1), friction=(0.3, 0.005, 0.0001), priority=1,
                         solref=objs.CONTACT_SOLREF, solimp=objs.CONTACT_SOLIMP)
                parts[part] = body
            self._rack_bodies.append(parts)

    def _family_collision_geoms(self) -> list[mjcf.Element]:
        return [body.find_all("geom")[0] for parts in self._rack_bodies for body in parts.values()]

    def rack_geometry(self, params: Params | None = None) -> list[dict[str, float]]:
        """Per rack: centre x/y, half length along x, shelf height (bottom face) above the table."""
        p = self.params if params is None else params
        return [{"x": RACK_X, "y": RACK_Y[k], "half_length": 0.5 * p["rack_length"],
                 "height": float(p[f"rack{k}_height"])} for k in range(2)]

    def _apply_family_params(self, physics: mjcf.Physics, params: Params) -> None:
        m, d = physics.model.ptr, physics.data.ptr
        for k, rack in enumerate(self.rack_geometry(params)):
            hl, h = rack["half_length"], rack["height"]
            boxes = {
                "plate": ((rack["x"], rack["y"], h + PLATE_HALF_THICKNESS),
                          (hl, RACK_HALF_DEPTH, PLATE_HALF_THICKNESS)),
                "leg0": ((rack["x"] - hl + LEG_HALF_WIDTH, rack["y"], 0.5 * h),
                         (LEG_HALF_WIDTH, RACK_HALF_DEPTH, 0.5 * h)),
                "leg1": ((rack["x"] + hl - LEG_HALF_WIDTH, rack["y"], 0.5 * h),
                         (LEG_HALF_WIDTH, RACK_HALF_DEPTH, 0.5 * h)),
            }
            for part, (pos, half) in boxes.items():
                body = m.body(f"rack{k}_{part}").id
                geom = m.body_geomadr[body]
                m.body_pos[body] = pos
                m.geom_size[geom] = half
                m.geom_aabb[geom] = (0.0, 0.0, 0.0, *half)
                m.geom_rbound[geom] = float(np.linalg.norm(half))
                m.bvh_aabb[m.body_bvhadr[body]] = (0.0, 0.0, 0.0, *half)
        present = self.present_categories(params)
        for category in objs.CATEGORIES:
            where = params[f"{category}_destination"]
            if where == "table" or category not in present:
                self.set_marker(d, m, category, HIDDEN, 0.03)
                continue
            rack = self.rack_geometry(params)[int(where[4])]
            z = rack["height"] + 2 * PLATE_HALF_THICKNESS + 0.001 if where.endswith("top") \
                else 0.001
            self.set_marker(d, m, category, np.array([rack["x"], rack["y"], z]), 0.04)

    def _finger_command(self, action: np.ndarray) -> float | None:
        return float(np.clip(action[3], 0.0, 1.0))

    def _gripper_features(self, physics: mjcf.Physics) -> np.ndarray:
        q = physics.data.ptr.qpos[self._ids["fingers_qpos"]]
        closed = 1.0 - float(np.mean(q)) / FINGER_TRAVEL
        return np.append(physics.data.ptr.site_xpos[self._ids["tip"]], closed)

    def _resolve_ids(self, physics: mjcf.Physics) -> dict:
        ids = super()._resolve_ids(physics)
        name = physics.model.name2id
        ids["plates"] = [name(f"rack{k}_plate", "geom") for k in range(2)]
        ids["table"] = name("table_top", "geom")
        ids["pads"] = {name(f"{self.robot.mjcf_model.model}/{side}_finger_pad", "geom")
                       for side in ("left", "right")}
        return ids

    def resting(self, physics: mjcf.Physics) -> np.ndarray:
        """Per slot: (touches its destination's supporting surface, touches a finger pad), from
        this step's contacts. The support is the rack's shelf for a top destination and the
        table for one beneath. Vectorised over the contact list (a Python loop over contacts
        was 5% of a control step)."""
        out = np.zeros((N_SLOTS, 2), dtype=bool)
        pairs = physics.data.ptr.contact.geom            # (ncon, 2) geom ids
        if not len(pairs):
            return out
        for i, geom in enumerate(self._ids["slot_geoms"]):
            mine = pairs == geom
            touching = mine.any(axis=1)
            if not touching.any():
                continue
            other = np.where(mine[:, 0], pairs[:, 1], pairs[:, 0])[touching]
            out[i, 0] = self._support[i] >= 0 and bool(np.any(other == self._support[i]))
            out[i, 1] = bool((other[:, None] == self._pads).any())
        return out

    def _supports(self) -> np.ndarray:
        """Per slot: the geom its destination rests on (shelf or table), -1 for none."""
        support = np.full(N_SLOTS, -1)
        for i in range(N_SLOTS):
            where = self.params.get(f"{self.params[f'object{i}_category']}_destination", "table")
            if where != "table":
                support[i] = (self._ids["plates"][int(where[4])] if where.endswith("top")
                              else self._ids["table"])
        return support

    def at_destination(self, physics: mjcf.Physics) -> np.ndarray:
        """Per slot: whether the object rests at its category's destination (rack destinations
        only; objects whose category belongs on the table never count): inside the shelf's
        footprint, on the shelf or under it, touching that surface and neither finger pad.
        Why the contacts: an object still held in the closed gripper 7 mm above the table was
        paid for before, and often never released. The contact list is read only when some
        object is where it belongs (most steps none is: the scan was 5% of a TidyEnv step)."""
        positions = self.object_positions(physics)
        racks = self.rack_geometry()
        out = np.zeros(N_SLOTS, dtype=bool)
        for i in range(N_SLOTS):
            category = self.params[f"object{i}_category"]
            if category == "none" or self.params[f"{category}_destination"] == "table":
                continue
            where = self.params[f"{category}_destination"]
            rack = racks[int(where[4])]
            x, y, z = positions[i]
            half_h = objs.CATEGORY_SPECS[category].half_height(self.params[f"object{i}_size"])
            inside = (abs(x - rack["x"]) < rack["half_length"] - LEG_HALF_WIDTH
                      and abs(y - rack["y"]) < RACK_HALF_DEPTH)
            shelf_top = rack["height"] + 2 * PLATE_HALF_THICKNESS
            if where.endswith("top"):
                out[i] = inside and abs(z - half_h - shelf_top) < 0.01   # on the shelf
            else:
                out[i] = inside and z < rack["height"] and z - half_h < 0.01
        if out.any():
            contacts = self.resting(physics)
            out &= contacts[:, 0] & ~contacts[:, 1]
        return out

    def _on_episode_start(self, physics: mjcf.Physics) -> None:
        self._rewarded = np.zeros(N_SLOTS, dtype=bool)
        self._support = self._supports()
        self._pads = np.array(sorted(self._ids["pads"]))

    def make_oracle(self) -> TidyOracle:
        return TidyOracle(self)

    def return_bound(self) -> float:
        """The largest return any policy can collect in this task instance: 1 per present object
        whose category belongs on or under a rack, each paid once."""
        return float(sum(self.params[f"object{i}_category"] != "none"
                         and self.params[f"{self.params[f'object{i}_category']}_destination"]
                         != "table" for i in range(N_SLOTS)))

    def _reward(self, physics: mjcf.Physics) -> float:
        if np.all(self._rewarded | (self._support < 0)):
            return 0.0                  # nothing left to pay (table destinations never pay)
        arrived = self.at_destination(physics) & ~self._rewarded
        self._rewarded |= arrived
        return float(arrived.sum())


class TidyOracle:
    """Pick each object whose category belongs on or under a rack, carry it there, release it."""

    def __init__(self, task: TidyTask) -> None:
        self.task = task
        self._plan: list[tuple[np.ndarray, float]] = []
        self._active: int | None = None
        self._issued = 0
        self._done: set[int] = set()

    def _pending(self) -> list[int]:
        p = self.task.params
        return [i for i in range(N_SLOTS) if p[f"object{i}_category"] != "none"
                and p[f"{p[f'object{i}_category']}_destination"] != "table"
                and i not in self._done]

    def _make_plan(self, i: int, obs: dict) -> list[tuple[np.ndarray, float]]:
        """Waypoints (fingertip position, finger closure) for one pick-and-place."""
        p = self.task.params
        category = p[f"object{i}_category"]
        size = float(p[f"object{i}_size"])
        half_h = objs.CATEGORY_SPECS[category].half_height(size)
        pos = np.asarray(obs["objects"][i, :3])
        where = p[f"{category}_destination"]
        rack = self.task.rack_geometry()[int(where[4])]
        grasp_z = max(0.01, pos[2] - 0.02)
        shelf_top = rack["height"] + 2 * PLATE_HALF_THICKNESS
        plan = [(np.array([pos[0], pos[1], 0.12]), 0.0),
                (np.array([pos[0], pos[1], grasp_z]), 0.0),
                (np.array([pos[0], pos[1], grasp_z]), 1.0)]
        if where.endswith("top"):
            carry_z = shelf_top + 2 * half_h + 0.04
            drop = np.array([rack["x"], rack["y"], shelf_top + grasp_z + 0.01])
            plan += [(np.array([pos[0], pos[1], carry_z]), 1.0),
                     (np.array([rack["x"], rack["y"], carry_z]), 1.0),
                     (drop, 1.0), (drop, 0.0), (drop + (0, 0, 0.08), 0.0)]
        else:
            side = -np.sign(rack["y"])
            low_z = grasp_z + 0.01
            front = np.array([rack["x"], rack["y"] + side * (RACK_HALF_DEPTH + 0.05), low_z])
            inside = np.array([rack["x"], rack["y"] + side * 0.01, low_z])
            plan += [(np.array([pos[0], pos[1], low_z]), 1.0), (front, 1.0), (inside, 1.0),
                     (inside, 0.0), (front, 0.0)]
        return plan

    def __call__(self, timestep: dm_env.TimeStep) -> np.ndarray:
        obs = timestep.observation
        if timestep.first():
            self._plan, self._active, self._issued, self._done = [], None, 0, set()
        if self._active is not None and not self._plan:
            self._done.add(self._active)
            self._active = None
        pending = self._pending()
        if self._active is None and pending:
            self._active = pending[0]
            self._plan = self._make_plan(self._active, obs)
            self._issued = 0
        tip = np.asarray(obs["gripper"][:3])
        # A waypoint is done once the fingertip is there and it was commanded at least once
        # (a finger-only waypoint takes exactly one step).
        while self._plan and self._issued > 0 and np.linalg.norm(tip - self._plan[0][0]) < 0.02:
            self._plan.pop(0)
            self._issued = 0
        if not self._plan:
            return np.append(self.task.workspace.to_action(tip + (0, 0, 0.05)), 0.0)
        self._issued += 1
        target, closure = self._plan[0]
        return np.append(self.task.workspace.to_action(target), closure)
