"""What a person (or a scene option) does to a SimCell's product: spoil a seal, withhold a part
and place it later, cover parts with a skirt, bump the product along the table."""

from __future__ import annotations

import math

import pybullet as p

from app.errors import BadInput
from app.sim.cell_state import CellState
from app.sim.clutter import footprint_distance
from app.sim.world import footprint, in_deposit, skirt_walls, wake


class SceneChanges(CellState):
    """Changes to the product on a SimCell's table, by part id, name or type."""

    def _matching_parts(self, keys: list[str]) -> list[str]:
        """Ids of removable parts named by id, name or type."""
        wanted = {k.lower() for k in keys}
        return [s.id for s in self.product.parts
                if s.rests_on and wanted & {s.id.lower(), s.name.lower(), s.type.lower()}]

    def spoil_seal(self, keys: list[str], radius: float) -> list[str]:
        """Make the named parts' top centres unable to hold the cup within `radius` m (a hole
        or a raised label there); returns their ids."""
        ids = self._matching_parts(keys)
        self.scene.no_seal.update({pid: radius for pid in ids})
        return ids

    def withhold(self, keys: list[str]) -> list[str]:
        """Leave parts out of the product, as if never delivered; what rested on them settles."""
        ids = [pid for pid in self._matching_parts(keys) if pid in self.scene.parts]
        for pid in ids:
            p.removeBody(self.scene.parts.pop(pid), physicsClientId=self.cid)
        self.withheld += ids
        if ids:
            wake(self.cid, list(self.scene.parts.values()))  # what rested on them falls
            self.motion.idle(0.5)
        return ids

    def cover(self, keys: list[str]) -> list[str]:
        """Rebuild the named parts with a skirt down to what their supports stand on (see
        app.sim.world.skirt_walls), so no camera sees what lies under them until they are
        lifted; same id, pose, mass and colour. Returns the ids that got a skirt (a part with
        nothing under it gets none)."""
        ids = []
        for pid in self._matching_parts(keys):
            try:
                walls = skirt_walls(self.product, pid)
            except ValueError as exc:
                raise BadInput(f"scene_options.cover: {exc}") from exc
            if not walls:
                continue
            self.skirts[pid] = walls
            ids.append(pid)
            old = self.scene.parts.get(pid)
            if old is None:
                continue  # withheld: built with its skirt when a person places it
            pos, quat = p.getBasePositionAndOrientation(old, physicsClientId=self.cid)
            p.removeBody(old, physicsClientId=self.cid)
            self.checker.labels.pop(old, None)
            self._build_part(pid, pos, quat)
        if ids:
            self._last_frames.clear()  # a reused body id at the same pose would look unchanged
        return ids

    def place_missing(self, keys: list[str]) -> list[str]:
        """Do what a person asked to fetch a part would: put it where it belongs, and put back
        on top of it whatever of the product (not yet in the deposit) had slumped into its place."""
        ids = [pid for pid in self._matching_parts(keys) if pid in self.withheld]
        for pid in ids:
            above = [s.id for s in self.product.parts if pid in s.rests_on]
            self._spawn_withheld(pid)
            while above:
                part = above.pop()
                body = self.scene.parts.get(part)
                pos = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)[0] \
                    if body is not None else None
                if pos is not None and not in_deposit(pos, self.deposit_world):
                    pose = self.initial_poses[part]
                    p.resetBasePositionAndOrientation(body, pose["pos"], pose["quat"],
                                                      physicsClientId=self.cid)
                    above += [s.id for s in self.product.parts if part in s.rests_on]
        if ids:
            wake(self.cid, list(self.scene.parts.values()))
            self.motion.idle(0.5)
        return ids

    def disturb(self, dx: float, dy: float) -> None:
        """Shift the product (and its support) on the table, as a person bumping it would.

        Parts already in the deposit tray stay; the base's scoring goal moves with it, since
        where the robot should leave the base is where the product now stands. Clutter the
        product would run into is pushed along with it (the 3D view keeps it where it stood)."""
        cid = self.cid
        bodies = [b for b in self.scene.parts.values()
                  if not in_deposit(p.getBasePositionAndOrientation(b, physicsClientId=cid)[0],
                                    self.deposit_world)]
        if self.scene.support is not None:
            bodies.append(self.scene.support)
        self._shifted += (dx, dy)
        bodies += self._clutter_in_the_way()
        for body in bodies:
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            p.resetBasePositionAndOrientation(body, (pos[0] + dx, pos[1] + dy, pos[2]), quat,
                                              physicsClientId=cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
        wake(cid, list(self.scene.parts.values()))
        base = self.initial_poses[self.product.base.id]["pos"]
        self.initial_poses[self.product.base.id]["pos"] = [base[0] + dx, base[1] + dy, base[2]]
        self._settle()
        self.motion.record_frame()

    def _clutter_in_the_way(self) -> list[int]:
        """The clutter bodies the product's footprint overlaps, shifted as disturbs moved it."""
        centre, half = footprint(self.product, self._built)
        out = []
        for item, body in zip(self.clutter, self.scene.clutter, strict=True):
            pos = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)[0]
            gap = footprint_distance(pos, tuple(centre + self._shifted), tuple(half),
                                     self._built.yaw)
            if gap < math.hypot(*item.size[:2]) / 2 + 0.005:
                out.append(body)
        return out
