"""The arm: a fixed-base URDF multibody driven kinematically, with FK and iterative IK."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pybullet as p

from app.sim.light_urdf import light_urdf
from app.sim.robot import RobotTemplate
from app.sim.robot_defaults import chain_span
from app.sim.robot_urdf import resolve

# The tool's z axis pointing straight down, x along world +x.
DOWN = p.getQuaternionFromEuler((np.pi, 0.0, 0.0))
MOTOR_FORCE = 1e4  # N m: far beyond any load, so commanded motion is exact
UNREACHED = 0.01  # m of IK residual past which the tool is turned about its axis and tried again
# IK's damping per joint when a held joint lies between the base and the tool: pybullet's own
# for the arm's joints, and so much for the held one that IK leaves it where it is.
IK_DAMPING = 0.1
HELD_DAMPING = 1e4
SPAN_MARGIN = 0.01  # m past the span still tried: a point on the bound is not refused by rounding


class Arm:
    """One robot from its template: joint state, tool point pose and inverse kinematics."""

    def __init__(self, cid: int, template: RobotTemplate, *, full_visuals: bool = False):
        self.cid = cid
        template = resolve(template)  # indices only, every field filled (a no-op if it is)
        self.template = template
        base = template.base_pose
        urdf = template.urdf_path()
        if template.sim_visuals == "collision" and not full_visuals:  # see light_urdf
            urdf = light_urdf(urdf)
        self.body = p.loadURDF(urdf, basePosition=base.xyz,
                               baseOrientation=p.getQuaternionFromEuler(base.rpy),
                               useFixedBase=True, physicsClientId=cid)
        self.joints = list(template.arm_joints)
        self.tool_link = template.tool_link
        self.tool_offset = template.tool_offset
        info = [p.getJointInfo(self.body, j, physicsClientId=cid)
                for j in range(p.getNumJoints(self.body, physicsClientId=cid))]
        # pybullet's IK works on every movable joint, in joint-index order.
        self._movable = [i[0] for i in info if i[2] != p.JOINT_FIXED]
        self._lo = np.array([i[8] for i in info if i[2] != p.JOINT_FIXED])
        self._hi = np.array([i[9] for i in info if i[2] != p.JOINT_FIXED])
        # URDF continuous joints come as lower >= upper; a planner needs finite bounds.
        free = self._hi <= self._lo
        self._lo[free], self._hi[free] = -2 * np.pi, 2 * np.pi
        self._arm_idx = [self._movable.index(j) for j in self.joints]
        self.lower = self._lo[self._arm_idx]
        self.upper = self._hi[self._arm_idx]
        self.home = np.asarray(template.home, float)
        # Movable joints between the base and the tool that are not the arm's (a torso lift
        # held still): IK must not move them, since only the arm's joints are set from it.
        chain, link = set(), self.tool_link
        while link >= 0:
            chain.add(link)
            link = info[link][16]
        free = set(self.joints) | set(template.coupled_joints)  # a linkage's joint follows
        self._damping = [HELD_DAMPING if j in chain and j not in free else IK_DAMPING
                         for j in self._movable]
        self._held_in_chain = any(d == HELD_DAMPING for d in self._damping)
        # Linkage-driven joints as a matrix: q_coupled = C @ q_arm.
        self._coupled = list(template.coupled_joints)
        self._coupling = np.array([[template.coupled_joints[c].get(j, 0.0) for j in self.joints]
                                   for c in self._coupled]).reshape(len(self._coupled),
                                                                    len(self.joints))
        self.num_links = len(info)
        for j, q in template.fixed_joints.items():  # set once, then held by stiff motors
            p.resetJointState(self.body, j, q, physicsClientId=cid)
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=q,
                                    force=MOTOR_FORCE, physicsClientId=cid)
        self.set(self.home)
        self.drive(self.home)
        # The cup's tip never gets farther than `span` from the first arm joint (None: unknown).
        self.span = chain_span(self.body, cid, self.joints[0], self.tool_link, self.tool_offset)

    def beyond_span(self, target: np.ndarray) -> bool:
        """Whether `target` (world) lies out of reach whatever the posture (the first arm
        joint's place read each time: advice moves the base)."""
        if self.span is None:
            return False
        return float(np.linalg.norm(np.asarray(target) - self.shoulder())) > \
            self.span + SPAN_MARGIN

    def shoulder(self) -> np.ndarray:
        """Where the first arm joint sits in the world (beside the base on a torso)."""
        return np.asarray(p.getLinkState(self.body, self.joints[0], computeForwardKinematics=True,
                                         physicsClientId=self.cid)[4])

    def set(self, q: np.ndarray) -> None:
        """Put the arm joints at q (kinematics only: IK, collision checks, restoring)."""
        self._q = np.array(q, dtype=float)
        joints, values, _ = self._with_coupled(self._q, np.zeros(len(self.joints)))
        p.resetJointStatesMultiDof(self.body, joints, [[v] for v in values],
                                   physicsClientId=self.cid)

    def _with_coupled(self, q: np.ndarray, qd: np.ndarray) -> tuple[list[int], list, list]:
        """Arm joints plus the linkage-driven ones, with their positions and velocities."""
        if not self._coupled:
            return self.joints, list(q), list(qd)
        return (self.joints + self._coupled, list(q) + list(self._coupling @ q),
                list(qd) + list(self._coupling @ qd))

    def drive(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Command one control tick: joints at q moving at qd through the next physics step.

        Stiff velocity motors carry the joints along qd during the step (and hold them still
        when qd is 0), so the solver sees the arm move and a carried part follows without lag.
        """
        qd = np.zeros(len(self.joints)) if qd is None else np.asarray(qd, float)
        self._q = np.array(q, dtype=float)
        joints, values, speeds = self._with_coupled(self._q, qd)
        p.resetJointStatesMultiDof(self.body, joints, [[v] for v in values],
                                   targetVelocities=[[v] for v in speeds],
                                   physicsClientId=self.cid)
        p.setJointMotorControlArray(self.body, joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[float(v) for v in speeds],
                                    forces=[MOTOR_FORCE] * len(joints), physicsClientId=self.cid)

    def brake(self) -> None:
        """Stop at the last commanded pose with zero speed for the motors, which otherwise keep
        the last tick's velocity through every later physics step. The commanded pose, not the
        one physics stepped to since: it is the pose the last scene frame and the snapshot
        show, so nothing seen after a stop differs from where the arm stopped."""
        self.drive(self._q)

    def q(self) -> np.ndarray:
        """The commanded arm joint positions (the arm is kinematic: they are where it is)."""
        return self._q.copy()

    @contextmanager
    def probing(self) -> Iterator[None]:
        """Move the arm freely inside the block (IK, collision checks); restore it afterwards."""
        saved = self.q()
        try:
            yield
        finally:
            self.set(saved)

    def link_pose(self, link: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World position and 3x3 rotation of a link frame (the tool link by default)."""
        s = p.getLinkState(self.body, self.tool_link if link is None else link,
                           computeForwardKinematics=True, physicsClientId=self.cid)
        rot = np.asarray(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
        return np.asarray(s[4]), rot

    def tool_point(self) -> np.ndarray:
        """World position of the cup tip: the tool link moved tool_offset along its z axis."""
        pos, rot = self.link_pose()
        return pos + rot[:, 2] * self.tool_offset

    def ik(self, target: np.ndarray, orn: tuple[float, ...] | None = DOWN,
           seed: np.ndarray | None = None, *, nullspace: bool = True,
           iters: int = 12) -> tuple[np.ndarray, float]:
        """Joint positions putting the cup tip at target (tool orientation orn, or free if None).

        Returns (q, residual): metres of tip error plus 0.1 m per radian of pointing error when
        orn is given. With nullspace, the first solve is pulled towards seed (or home) to pick a
        sensible arm posture; plain solves from there converge precisely, which pybullet's
        null-space solver alone does not (it settles millimetres off).
        """
        target = np.asarray(target, float)
        if seed is None:
            # From home first; a target behind the home pose may need the arm swung round.
            q, err = self.ik(target, orn, self.home, nullspace=nullspace, iters=iters)
            if err < 2e-3:
                return q, err
            facing = self.facing(target)
            q2, err2 = self.ik(target, orn, facing, nullspace=nullspace, iters=iters)
            best = (q, err) if err <= err2 else (q2, err2)
            if best[1] >= UNREACHED and orn is not None and self.ik(
                    target, None, facing, nullspace=nullspace, iters=iters)[1] >= UNREACHED:
                return best  # not even the tip alone gets there: no turn of the cup will
            for turned in self._cup_turns(orn):  # only when neither start reached the target
                for start in (self.home, facing):
                    if best[1] < UNREACHED:
                        return best
                    found = self.ik(target, turned, start, nullspace=nullspace, iters=iters)
                    best = found if found[1] < best[1] else best
            return best
        rest = np.asarray(seed, float)
        want_z = None
        if orn is not None:
            want_z = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
        best_q, best_err = rest, float("inf")
        with self.probing():
            self.set(rest)
            for k in range(iters):
                _, rot = self.link_pose()
                tool_z = rot[:, 2] if want_z is None else want_z
                q = self._solve(target - tool_z * self.tool_offset, orn, rest if
                                (nullspace and k == 0) else None)
                self.set(q)
                err = self._residual(target, want_z)
                if err < best_err:
                    best_q, best_err = q, err
                if err < 2e-4:
                    break
        return best_q, best_err

    def facing(self, target: np.ndarray) -> np.ndarray:
        """Home with the first joint turned by the target's azimuth from the home tool point.

        Every arm here has a vertical base joint first; for one that has not, this is merely
        another starting posture for IK.
        """
        with self.probing():
            self.set(self.home)
            base = self.shoulder()  # the first joint turns about its own axis, not the base's
            at_home = self.tool_point() - base
        to = np.asarray(target, float) - base
        turn = np.arctan2(to[1], to[0]) - np.arctan2(at_home[1], at_home[0])
        q = self.home.copy()
        q[0] = (q[0] + turn + np.pi) % (2 * np.pi) - np.pi
        return np.clip(q, self.lower, self.upper)

    @staticmethod
    def _cup_turns(orn: tuple[float, ...] | None) -> list[tuple[float, ...] | None]:
        """`orn` turned about the tool's own z axis by a quarter, a half and three quarters: a
        cup is round, so only where z points matters, but pybullet's IK solves for the whole
        orientation, and a wrist that cannot roll that far may reach with the tool turned."""
        if orn is None:
            return [None]
        # Quarter turns first; the eighths after them only when those failed too (a wrist that
        # rolls less than a quarter turn), so what reached before is reached as before.
        angles = (np.pi / 2, np.pi, -np.pi / 2, np.pi / 4, -np.pi / 4, 3 * np.pi / 4,
                  -3 * np.pi / 4)
        turns = [p.getQuaternionFromEuler((0.0, 0.0, a)) for a in angles]
        return [p.multiplyTransforms((0, 0, 0), orn, (0, 0, 0), t)[1] for t in turns]

    def _solve(self, link_target: np.ndarray, orn: tuple[float, ...] | None,
               rest: np.ndarray | None) -> np.ndarray:
        """One pybullet IK solve for the tool link, from the current joints; clipped to limits."""
        kwargs: dict = dict(maxNumIterations=100, residualThreshold=1e-5, physicsClientId=self.cid)
        if rest is not None:
            full_rest = [0.0] * len(self._movable)
            for k, idx in enumerate(self._arm_idx):
                full_rest[idx] = float(rest[k])
            kwargs.update(lowerLimits=list(self._lo), upperLimits=list(self._hi),
                          jointRanges=list(self._hi - self._lo), restPoses=full_rest)
        if self._held_in_chain:
            kwargs["jointDamping"] = self._damping
        args = (self.body, self.tool_link, link_target.tolist()) + ((orn,) if orn else ())
        sol = np.asarray(p.calculateInverseKinematics(*args, **kwargs))[self._arm_idx]
        return np.clip(self._into_limits(sol), self.lower, self.upper)

    def _into_limits(self, q: np.ndarray) -> np.ndarray:
        """Angles shifted by whole turns into their joint's range where possible, for a joint
        whose range is offset from zero (the Jaco's joint 2 runs 0.82..5.46 rad) or whose home
        lies beyond half a turn (the Jaco's joint 1, at 4.71): pybullet's IK answers around
        zero or drifts past the limit, and the angle would be clipped to a limit instead.
        Other joints keep the clip, so the built-in arms solve exactly as before."""
        q = q.copy()
        for k, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
            if lo <= 0.0 <= hi and abs(self.home[k]) <= np.pi:
                continue  # a range around zero, used around zero: the limit is meant
            turns = np.ceil((lo - q[k]) / (2 * np.pi)) if q[k] < lo else \
                -np.ceil((q[k] - hi) / (2 * np.pi)) if q[k] > hi else 0.0
            if lo <= q[k] + turns * 2 * np.pi <= hi:
                q[k] += turns * 2 * np.pi
        return q

    def _residual(self, target: np.ndarray, want_z: np.ndarray | None) -> float:
        """Position error of the cup tip, plus pointing error (0.1 m per radian)."""
        err = float(np.linalg.norm(self.tool_point() - target))
        if want_z is not None:
            _, rot = self.link_pose()
            cos = np.clip(float(rot[:, 2] @ want_z), -1.0, 1.0)
            err += 0.1 * float(np.arccos(cos))  # only the pointing direction matters for a cup
        return err
