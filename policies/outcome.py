"""Measuring a shot's outcome by camera (seed 001, Sec. V-B: "the positions of both blocks are
detected by a calibrated camera").

The overhead lane camera finds its own pose from surveyed ArUco fiducials beside the lane
(`perception.camera.camera_pose_from_fiducials`), then each block is found by its colour and
its top-face centre back-projected onto the plane of the block tops. Everything comes from the
cell's `robots.cell.ShotLog` (the image once the blocks rest, the camera's intrinsics and the
surveyed fiducials: `LaneView`); no simulator state is read here. `observe_shot` is the whole
look after a shot: what a decision that learns from a shot may use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from perception.camera import (CameraIntrinsics, MarkerNotFound, camera_pose_from_fiducials,
                               find_color_blobs, pixels_to_plane)
from robots.cell import LaneView, ShotLog

__all__ = ["BlockNotSeen", "LaneCamera", "ShotObservation", "lane_camera", "measure_blocks", "observe_shot"]


class BlockNotSeen(MarkerNotFound):
    """A block of the requested colour is not in the lane camera's view."""


@dataclass(frozen=True)
class ShotObservation:
    """What the cell itself knows of one shot: nothing here is read from the simulator's state.

    release_x_m [m] / release_v_mps [m/s]: where and how fast the robot let a go, as it knows
        it. "arm": the arm's measured TCP (the jaw centre) at the release instant: its x and its
        velocity along the lane (`Robot.timed_release`), not the block body's velocity. "block"
        (no arm delivers): the commanded x_r and v_r; the release errors an arm would add
        (timing, speed tracking, grasp offset: `NoiseModel`) stay unknown to the robot and
        belong in a learner's likelihood (`release_sigma_m`), never in these numbers.
    release_from: "measured TCP" or "commanded (block mode: no arm to measure)".
    stop_a_m / stop_b_m [m]: x of a's and b's rest positions measured by the lane camera
        (NaN b for a slide); lateral_a_m / lateral_b_m: their y from the lane centre line [m].
    """

    release_x_m: float
    release_v_mps: float
    release_from: str
    stop_a_m: float
    stop_b_m: float
    lateral_a_m: float
    lateral_b_m: float



@dataclass(frozen=True)
class LaneCamera:
    """The lane camera: intrinsics and its pose `T_base_cam` found from the fiducials."""

    intrinsics: CameraIntrinsics
    T_base_cam: np.ndarray


def lane_camera(view: LaneView, image: np.ndarray) -> LaneCamera:
    """Place the lane camera from the fiducials it sees in `image` (intrinsics: `view`'s)."""
    intr = CameraIntrinsics(K=np.asarray(view.K, float), dist=np.asarray(view.dist, float),
                            width=view.width_px, height=view.height_px)
    T = camera_pose_from_fiducials(image, intr, dict(view.fiducial_poses), view.fiducial_marker_m)
    return LaneCamera(intr, T)


def measure_blocks(image: np.ndarray, camera: LaneCamera, colors: Mapping[str, Sequence[float]],
                   top_z_m: float) -> dict[str, np.ndarray]:
    """Where each block (by colour name -> rgb in [0, 1]) is in `image`: (x, y) [m] of its top-face
    centre in the base frame. `BlockNotSeen` names a block that is not in view (e.g. slid off the lane)."""
    out = {}
    for name, rgb in colors.items():
        blobs = find_color_blobs(image, rgb)
        if not blobs:
            raise BlockNotSeen(f"block {name!r} (colour {tuple(rgb)}) is not in the lane camera's "
                               "view; it may have left the lane")
        out[name] = pixels_to_plane(blobs[0][0][None, :], camera.intrinsics, camera.T_base_cam, top_z_m)[0, :2]
    return out


def observe_shot(log: ShotLog) -> ShotObservation:
    """What the cell observed of a shot: the release as the robot knows it and the stops of the
    blocks in `log.colors` (a, and b unless it was a slide) measured in the lane image."""
    view = log.lane_view
    if log.stops_m is not None:        # a cell that states the stops (the dry run: the plan's)
        seen = {k: np.asarray(log.stops_m[k], float) for k in log.colors}
    else:
        seen = measure_blocks(log.lane_image, lane_camera(view, log.lane_image), log.colors, view.block_top_z_m)
    y0 = float(view.lane_y_m)
    nan2 = (float("nan"), float("nan"))
    (ca, cya) = (float(seen["a"][0]), float(seen["a"][1]) - y0)
    (cb, cyb) = (float(seen["b"][0]), float(seen["b"][1]) - y0) if "b" in seen else nan2
    return ShotObservation(release_x_m=float(log.release_x_m), release_v_mps=float(log.release_v_mps),
                           release_from=log.release_from, stop_a_m=ca, stop_b_m=cb,
                           lateral_a_m=cya, lateral_b_m=cyb)
