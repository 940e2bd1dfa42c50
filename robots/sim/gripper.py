"""The simulated gripper of `robots.sim_ur5.SimUR5` (a mixin: it uses the arm's PyBullet ids,
`world`, `kin` and motions).

Grasping: contact grasping of a 4 cm block in PyBullet's rigid jaws is unstable (it squirts or
drifts), so the gripper holds by a documented GRASP CONSTRAINT: `gripper_close()` attaches the
object found between the jaws with a `JOINT_FIXED` constraint at its current relative pose;
`gripper_open()` removes it (the object keeps the hand's velocity: the curling release of seed
001 Sec. V) and draws the finger pads apart. The URDF's jaw boxes never collide with the tool
or the blocks (the arm's other links do), so a released block is never kicked by the fingers.
The simulator's own pick of the tool (`pick_tool`, ground truth) is for tests and benches; the
policies locate and grasp it by camera (`policies.locate`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pybullet as p

from robots.errors import RobotError
from robots.interface import reachable_or_raise

__all__ = ["JAW_CENTER_M", "JAW_HALF_GAP_M", "JAW_TIP_M", "SimGripper"]

#: Jaw centre along the flange z [m]: the ur5_gripper URDF's finger boxes span z = 0.01..0.06.
JAW_CENTER_M = 0.035
#: Fingertips along the flange z [m].
JAW_TIP_M = 0.06
#: Half inner gap of the jaws along the flange x [m]: fingers at x = +-0.03, 5 mm thick.
JAW_HALF_GAP_M = 0.0275


class SimGripper:
    """Jaws, grasp constraint and finger pads of the simulated arm (module docstring)."""

    # ============================================================== Robot: gripper
    def _graspables(self) -> list[int]:
        return [self.world.tool_id, *self.world.blocks]

    def _sync_collision_filters(self) -> None:
        for body in self._graspables():
            for link in self._hand_links:
                p.setCollisionFilterPair(self._r, body, link, -1, 0, physicsClientId=self._c)

    def _between_jaws(self) -> int | None:
        """The graspable body whose centre lies in the jaw region (closest to the jaw centre)."""
        T_f = self._flange_pose()
        jaw = T_f[:3, :3] @ np.array([0, 0, JAW_CENTER_M]) + T_f[:3, 3]
        best, best_d = None, math.inf
        for body in self._graspables():
            lo, hi = p.getAABB(body, -1, physicsClientId=self._c)
            lo, hi = np.asarray(lo), np.asarray(hi)
            # Overlap of the body's box with the jaw segment (flange z from 0.01 to 0.06 m).
            seg = [T_f[:3, 3] + T_f[:3, 2] * z for z in np.linspace(0.01, 0.06, 11)]
            inside = [np.all(s >= lo - 1e-3) and np.all(s <= hi + 1e-3) for s in seg]
            if not any(inside):
                continue
            centre = 0.5 * (lo + hi)
            lateral = centre - jaw
            lateral -= T_f[:3, 2] * (lateral @ T_f[:3, 2])
            d = float(np.linalg.norm(lateral))
            if d < JAW_HALF_GAP_M and d < best_d:
                best, best_d = body, d
        return best

    def _flange_pose(self) -> np.ndarray:
        s = p.getLinkState(self._r, self._flange_link, computeForwardKinematics=1,
                           physicsClientId=self._c)
        T = np.eye(4)
        T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
        T[:3, 3] = s[4]
        return T

    def gripper_close(self) -> int | None:
        """Close the jaws; the body between them (tool or block) is held by a fixed constraint.

        Returns its PyBullet body id, or None when the jaws closed on nothing.
        """
        self._sync_collision_filters()
        self._jaws_open = False
        if self._held is None:
            body = self._between_jaws()
            if body is not None:
                T_f = self._flange_pose()
                pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self._c)
                inv_pos, inv_quat = p.invertTransform(T_f[:3, 3].tolist(),
                                                      _quat(T_f[:3, :3]))
                rel_pos, rel_quat = p.multiplyTransforms(inv_pos, inv_quat, pos, quat)
                self._grasp_cid = p.createConstraint(
                    self._r, self._flange_link, body, -1, p.JOINT_FIXED, (0, 0, 0),
                    parentFramePosition=rel_pos, childFramePosition=(0, 0, 0),
                    parentFrameOrientation=rel_quat, childFrameOrientation=(0, 0, 0, 1),
                    physicsClientId=self._c)
                p.changeConstraint(self._grasp_cid, maxForce=self.config.grasp_max_force_n,
                                   physicsClientId=self._c)
                self._held = body
                # draw the pads on the object's faces (its half width across the jaws)
                lo, hi = p.getAABB(body, -1, physicsClientId=self._c)
                across = np.abs(T_f[:3, 0]) @ (0.5 * (np.asarray(hi) - np.asarray(lo)))
                self._closed_half_m = float(min(JAW_HALF_GAP_M, across + 0.001))
        self._update_finger_pads()
        for _ in range(5):
            self._step()
        return self._held

    def gripper_open(self) -> None:
        """Open the jaws: the held body (if any) is let go with the hand's current velocity."""
        if self._grasp_cid is not None:
            p.removeConstraint(self._grasp_cid, physicsClientId=self._c)
        self._grasp_cid, self._held = None, None
        self._jaws_open = True
        self._update_finger_pads()

    @property
    def held(self) -> int | None:
        """PyBullet body id of what the gripper holds (None when empty)."""
        return self._held

    def _make_finger_pads(self) -> list[int]:
        """Two visual-only finger pads (no collision) drawn open or closed on the URDF jaws."""
        c = self._c
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(0.004, 0.012, 0.022),
                                  rgbaColor=(0.2, 0.2, 0.25, 1), physicsClientId=c)
        return [p.createMultiBody(0, -1, vis, basePosition=(0, 0, -1), physicsClientId=c)
                for _ in range(2)]

    def _update_finger_pads(self) -> None:
        T_f = self._flange_pose()
        if self._jaws_open:
            half = JAW_HALF_GAP_M
        else:
            half = self._closed_half_m if self._held is not None else 0.008
        q = _quat(T_f[:3, :3])
        for sign, body in zip((1.0, -1.0), self._finger_ids):
            pos = T_f[:3, :3] @ np.array([sign * (half - 0.004), 0.0, JAW_CENTER_M + 0.005]) + T_f[:3, 3]
            p.resetBasePositionAndOrientation(body, pos.tolist(), q, physicsClientId=self._c)

    def tool_grasp_pose(self) -> np.ndarray:
        """The TCP pose that puts the jaws around the tool on its stand, TCP on the tool's pad.

        Ground truth from the simulator (a policy finds it by camera instead); orientation: the
        tool axis along the TCP z, the TCP yaw of `q_home`.
        """
        T_tool = self.world.T_world_tool()
        T = self.kin.fk(self.model.q_home)
        T[:3, 3] = T_tool[:3, 3] - T_tool[:3, 2] * self.world.tool_pad_offset_m
        return T

    def grasp_pose_for(self, body: int, tip_clearance_m: float = 0.003) -> np.ndarray:
        """The TCP pose that grasps `body` (a block) from above: jaws pointing down, fingers
        across the lane (base y, the yaw of `q_home`), as deep as possible while the fingertips
        stay `tip_clearance_m` [m] above the body's bottom (so they never touch the lane)."""
        pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=self._c)
        lo, hi = p.getAABB(body, -1, physicsClientId=self._c)
        half_h = 0.5 * (hi[2] - lo[2])
        T_obj = self.kin.fk(self.model.q_home)
        T_obj[:3, 3] = pos
        T_flange_obj = np.eye(4)
        # object centre at flange depth c: its bottom is at c + half_h, the fingertips at JAW_TIP_M
        T_flange_obj[2, 3] = max(JAW_TIP_M - half_h + tip_clearance_m, JAW_CENTER_M)
        return T_obj @ np.linalg.inv(T_flange_obj) @ self.model.config.tcp_offset

    def pick_tool(self, speed_mps: float = 0.1, clearance_m: float = 0.08) -> int:
        """Pick the tool off its stand (ground-truth pose): above, down, close, up. Returns its id."""
        T = self.tool_grasp_pose()
        T_above = T.copy()
        T_above[:3, 3, ] += np.array([0.0, 0.0, clearance_m])
        self.move_joints(reachable_or_raise(self.kin, T_above, self._q_cmd, "tool approach"))
        self.move_linear(T, speed_mps, 0.5)
        held = self.gripper_close()
        if held != self.world.tool_id:
            raise RobotError(f"pick_tool: the jaws closed on {held!r}, not the tool "
                             f"(body {self.world.tool_id})")
        self.move_linear(T_above, speed_mps, 0.5)
        return held


def _quat(R: np.ndarray) -> list[float]:
    x, y, z, w = pin.Quaternion(np.asarray(R)).coeffs()
    return [float(x), float(y), float(z), float(w)]
