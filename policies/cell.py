"""The simulated cell as the policies use it: world + SimUR5 + camera calibration, the ChArUco
board the arm shows the camera, the tool's geometry and placement, the swipe site on the patch.

Shared by `curlbot calibrate / locate / record / curl`, their benches and the tests, so that
each builds the same cell the same way (seed 001 Sec. IV-A: device location, haptic and sound
recording; everything here is simulation-side: a real cell has its own calibration file,
tool geometry and surveyed swipe site).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

__all__ = ["BOARD", "DEFAULT_CALIBRATION", "PATCH_STIFFNESS_RANGE_NPM", "PLACEMENT_REGION",
           "SimBoard", "SimCell", "apply_surface", "calibration_report", "geometry_of",
           "nominal_intrinsics", "place_tool_in_world", "random_placements", "sim_calibration",
           "sim_site", "tool_truth"]

DEFAULT_CALIBRATION = "curlbot_camera.json"

#: Board held by the hand: 7 x 5 squares of 30 mm, 22 mm markers (ids from 10: not the tool's 7).
BOARD = dict(squares_x=7, squares_y=5, square_m=0.03, marker_m=0.022)


def nominal_intrinsics(world):
    """The camera's current nominal settings (what a stale calibration is checked against)."""
    from perception.camera import CameraIntrinsics
    cam = world.config.camera
    return CameraIntrinsics(K=world.camera_K, dist=np.zeros(5), width=cam.width_px, height=cam.height_px)


@dataclass
class SimBoard:
    """A ChArUco board drawn in the world, following the TCP at `T_tcp_board`.

    Default mount: face up (board z = -TCP z), centred 0.13 m in front of the TCP along the
    TCP's -y (base +x at the home pose), so the wrist never hides it from the camera above.
    """

    world: object
    board: object
    body: int
    T_tcp_board: np.ndarray

    @classmethod
    def create(cls, world, T_tcp_board: np.ndarray | None = None) -> "SimBoard":
        import cv2
        import pybullet as p
        import pybullet_data

        from perception.camera import board_image, charuco_board
        from robots.model import cache_dir

        board = charuco_board(**BOARD)
        path = cache_dir() / "charuco_7x5_30mm_22mm.png"
        if not path.exists():
            tmp = path.with_suffix(f".{os.getpid()}.png")
            cv2.imwrite(str(tmp), board_image(board, 100))
            tmp.replace(path)
        c = world.client
        size = (BOARD["squares_x"] * BOARD["square_m"], BOARD["squares_y"] * BOARD["square_m"])
        # A mesh cube maps the whole texture once per face (a GEOM_BOX would tile it).
        vis = p.createVisualShape(p.GEOM_MESH, fileName=os.path.join(pybullet_data.getDataPath(), "cube.obj"),
                                  meshScale=[size[0], size[1], 0.002], physicsClientId=c)
        body = p.createMultiBody(0, -1, vis, basePosition=(0, 0, -1), physicsClientId=c)
        tex = p.loadTexture(str(path), physicsClientId=c)
        p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=(1, 1, 1, 1), physicsClientId=c)
        if T_tcp_board is None:
            T_tcp_board = np.eye(4)
            T_tcp_board[:3, :3] = np.diag([-1.0, 1.0, -1.0])
            T_tcp_board[:3, 3] = (0.0, -0.13, 0.0)
        return cls(world, board, body, np.asarray(T_tcp_board, float))

    def follow(self, T_base_tcp: np.ndarray) -> None:
        import pybullet as p
        from robots.sim_ur5 import _quat

        T = np.asarray(T_base_tcp) @ self.T_tcp_board
        p.resetBasePositionAndOrientation(self.body, T[:3, 3].tolist(), _quat(T[:3, :3]),
                                          physicsClientId=self.world.client)

    def remove(self) -> None:
        import pybullet as p
        p.removeBody(self.body, physicsClientId=self.world.client)


def sim_calibration(world, robot, plan=None, progress: bool = False):
    """Calibrate the world's camera with the simulated arm showing a board; the board is then removed
    and the arm returned home. Returns a `CameraCalibration`."""
    from tqdm import tqdm

    from policies.locate import CalibrationPlan, calibrate_camera

    plan = plan or CalibrationPlan()
    prop = SimBoard.create(world)

    def capture():
        prop.follow(robot.tcp_pose())
        return world.render()

    bar = tqdm(total=plan.n_views, desc="calibration views", unit="view", disable=not progress, leave=False)

    def tick(i, n):
        bar.update(i - bar.n)

    try:
        cal = calibrate_camera(robot, capture, prop.board, plan, progress=tick)
    finally:
        bar.close()
        prop.remove()
    robot.move_joints(robot.model.q_home)
    return cal


def calibration_report(cal, world) -> dict:
    """Errors of a calibration against the simulator's truth: focal [%], principal point [px],
    camera position [mm] and rotation [deg]."""
    from perception.camera import pose_error

    K, K_true = cal.intrinsics.K, world.camera_K
    dp, dr = pose_error(cal.T_base_cam, world.T_world_cam)
    return {
        "rms_px": float(cal.rms_px),
        "fx_px": float(K[0, 0]), "fy_px": float(K[1, 1]), "f_true_px": float(K_true[0, 0]),
        "focal_error_pct": float(100 * max(abs(K[0, 0] - K_true[0, 0]), abs(K[1, 1] - K_true[1, 1])) / K_true[0, 0]),
        "principal_point_error_px": float(np.hypot(K[0, 2] - K_true[0, 2], K[1, 2] - K_true[1, 2])),
        "extrinsic_position_error_mm": dp * 1e3,
        "extrinsic_rotation_error_deg": float(np.degrees(dr)),
        "views_used": cal.notes.get("views_used"),
        "hand_eye_spread_mm": cal.notes.get("hand_eye_spread_mm"),
    }


#: Where random tool placements go [m, m, rad]: in the camera's view at the stand height, in
#: the arm's reach, clear of the swipe patch (x 0.25-0.65, y -0.5..-0.2).
PLACEMENT_REGION = dict(x=(0.22, 0.40), y=(-0.12, 0.16), yaw=(-math.pi, math.pi))


def geometry_of(world):
    """The `ToolGeometry` of the simulated tool (marker id and size, pad depth, stand height)."""
    from policies.locate import ToolGeometry
    t = world.config.tool
    return ToolGeometry(marker_id=t.marker_id, marker_m=t.marker_size_m,
                        pad_below_marker_m=t.body_size_m[2] + 0.002,
                        top_height_m=t.stand_size_m[2] + t.body_size_m[2] + 0.002)


def place_tool_in_world(world, x_m: float, y_m: float, yaw_rad: float) -> None:
    """Move the stand and the tool standing on it (upright) to (x, y) with the tool yawed."""
    import pybullet as p
    t, c = world.config.tool, world.client
    p.resetBasePositionAndOrientation(world.stand_id, (x_m, y_m, t.stand_size_m[2] / 2), (0, 0, 0, 1),
                                      physicsClientId=c)
    quat = p.getQuaternionFromEuler((0, 0, yaw_rad))
    p.resetBasePositionAndOrientation(world.tool_id, (x_m, y_m, t.stand_size_m[2] + t.body_size_m[2] / 2),
                                      quat, physicsClientId=c)
    p.resetBaseVelocity(world.tool_id, (0, 0, 0), (0, 0, 0), physicsClientId=c)


def random_placements(n: int, seed: int, region: dict | None = None) -> np.ndarray:
    """`n` seeded (x [m], y [m], yaw [rad]) placements uniformly in `region`."""
    r = region or PLACEMENT_REGION
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(*r["x"], n), rng.uniform(*r["y"], n), rng.uniform(*r["yaw"], n)], axis=1)


def tool_truth(world) -> np.ndarray:
    """True `T_base_marker` (printed face centre, marker axes) from the simulator."""
    return world.T_world_marker()


#: PyBullet contact stiffness of the patch [N/m] is the surface's, clipped to what the
#: simulated force loop holds steadily (measured; outside it, the press oscillates or the
#: solver's penetration recovery dominates).
PATCH_STIFFNESS_RANGE_NPM = (2.0e4, 2.0e5)


def apply_surface(world, surface) -> None:
    """Make the world's swipe patch behave like `surface` (kinetic mu, restitution, stiffness)."""
    k = float(np.clip(surface.stiffness_n_per_m, *PATCH_STIFFNESS_RANGE_NPM))
    world.set_surface(surface.mu_kinetic, surface.restitution, which="patch", stiffness_npm=k,
                      pad_mu_ratio=surface.pad_mu_ratio)


def sim_site(world, robot):
    """The swipe site on the world's patch: a 0.3 m track along +x, the sound track 4 cm beside it."""
    from policies.record import SwipeSite
    cx, cy = world.config.patch_center_xy_m
    return SwipeSite(start_xy_m=(cx - 0.15, cy - 0.02), surface_z_m=world.patch_top_z_m,
                     direction=(1.0, 0.0, 0.0), R_tool_down=robot.kin.fk(robot.model.q_home)[:3, :3])


@dataclass
class SimCell:
    """The simulated cell with everything the recording policy needs (world, arm, calibration)."""

    world: object
    robot: object
    calibration: object

    @classmethod
    def build(cls, seed: int = 0, calibration=None, calibration_path=None, calibrate: bool = False,
              progress: bool = False) -> "SimCell":
        from perception.camera import CameraCalibration
        from robots.sim.world import World
        from robots.sim_ur5 import SimUR5

        world = World(seed=seed)
        robot = SimUR5(world)
        if calibration is None:
            if calibrate or calibration_path is None:
                calibration = sim_calibration(world, robot, progress=progress)
                if calibration_path is not None:
                    calibration.save(calibration_path)
            else:
                calibration = CameraCalibration.load(calibration_path, expect=nominal_intrinsics(world))
        return cls(world, robot, calibration)

    def locate(self, frames: int = 1):
        from policies.locate import locate_tool
        return locate_tool(self.world.render, self.calibration, geometry_of(self.world), frames=frames)

    def grasp(self, config=None):
        from policies.locate import VIEW_CLEAR_Q, GraspConfig, grasp_tool
        return grasp_tool(self.robot, self.locate, config or GraspConfig(q_view_rad=VIEW_CLEAR_Q))

    def close(self) -> None:
        self.world.close()
