"""Measuring a shot's outcome by camera (seed 001, Sec. V-B: "the positions of both blocks are
detected by a calibrated camera").

The overhead lane camera finds its own pose from surveyed ArUco fiducials beside the lane
(`perception.camera.camera_pose_from_fiducials`), then each block is found by its colour and
its top-face centre back-projected onto the plane of the block tops. The simulator's state is
never read here: `curlbot curl` prints both, and the difference is the camera's error.
`measure_stops` is the whole look after a shot (arm out of the view, camera placed, blocks
found): what a decision that learns from a shot may use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from perception.camera import (CameraIntrinsics, MarkerNotFound, camera_pose_from_fiducials,
                               find_color_blobs, pixels_to_plane)
from robots.sim.world import World

__all__ = ["BLOCK_COLORS", "BlockNotSeen", "LaneCamera", "clear_view", "lane_camera", "measure_blocks",
           "measure_stops"]

#: Colours (rgb in [0, 1]) of the delivered block a and the target block b, as
#: `policies.curling` builds them.
BLOCK_COLORS = {"a": (0.1, 0.3, 0.9), "b": (0.8, 0.1, 0.1)}


class BlockNotSeen(MarkerNotFound):
    """A block of the requested colour is not in the lane camera's view."""


@dataclass(frozen=True)
class LaneCamera:
    """The lane camera: intrinsics and its pose `T_base_cam` found from the fiducials."""

    intrinsics: CameraIntrinsics
    T_base_cam: np.ndarray
    which: str = "lane"


def lane_camera(world: World) -> LaneCamera:
    """Place the lane camera from the fiducials it sees.

    Intrinsics: the camera's nominal K. The ChArUco routine (`curlbot calibrate`) recovers the
    simulated main camera's K within 0.2 %, and both cameras are the same pinhole model, so
    the lane camera is not recalibrated in simulation (a real cell calibrates it the same way).
    """
    cam = world.camera_config("lane")
    intr = CameraIntrinsics(K=world.camera_K_of("lane"), dist=np.zeros(5),
                            width=cam.width_px, height=cam.height_px)
    image = world.render_camera("lane")
    T = camera_pose_from_fiducials(image, intr, world.lane_fiducial_poses(), world.lane_fiducial_marker_m)
    return LaneCamera(intr, T)


def measure_blocks(world: World, camera: LaneCamera, colors: Mapping[str, Sequence[float]],
                   top_z_m: float, image: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Where each block (by colour name -> rgb in [0, 1]) is: (x, y) [m] of its top-face centre
    in the base frame. `BlockNotSeen` names a block that is not in view (e.g. slid off the lane)."""
    image = world.render_camera(camera.which) if image is None else image
    out = {}
    for name, rgb in colors.items():
        blobs = find_color_blobs(image, rgb)
        if not blobs:
            raise BlockNotSeen(f"block {name!r} (colour {tuple(rgb)}) is not in the lane camera's "
                               "view; it may have left the lane")
        out[name] = pixels_to_plane(blobs[0][0][None, :], camera.intrinsics, camera.T_base_cam, top_z_m)[0, :2]
    return out


def clear_view(robot) -> None:
    """Lift the arm 0.2 m clear of the blocks, then swing the base 90 deg away from the lane, so
    the overhead lane camera sees the blocks and not the hand."""
    T = robot.tcp_pose()
    T[2, 3] += 0.20
    robot.move_linear(T, 0.3, 1.0)
    q = np.array(robot.joints(), float)
    q[0] -= np.pi / 2
    robot.move_joints(q)


def measure_stops(world: World, robot, shot: str) -> dict[str, np.ndarray]:
    """Where the blocks rest after a shot, as the lane camera sees them: (x, y) [m] of a (and of
    b unless `shot` is a slide), base frame. `robot` (None when no arm delivered the shot) is
    moved out of the view first (`clear_view`); the camera places itself from the fiducials."""
    if robot is not None:
        clear_view(robot)
    camera = lane_camera(world)
    colors = {"a": BLOCK_COLORS["a"]} if shot == "slide" else dict(BLOCK_COLORS)
    return measure_blocks(world, camera, colors, world.lane_top_z_m + world.config.block_size_m)
