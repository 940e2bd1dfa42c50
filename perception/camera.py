"""Camera calibration and fiducial pose estimation (seed 001, Sec. IV-A stage 1: device location).

Three steps a robot cell needs before the camera can tell the arm where the tool is:

1. **Intrinsics** from images of a ChArUco board (`calibrate_intrinsics`), with the RMS
   reprojection error reported.
2. **Extrinsics** `T_base_cam` by eye-to-hand calibration: the robot holds a marker or board in
   front of the fixed camera in several poses (`calibrate_eye_to_hand`, OpenCV
   `calibrateHandEye` fed with base->gripper inverses, the documented eye-to-hand form).
3. **Marker pose** by PnP on the four corners of an ArUco marker (`estimate_marker_pose`),
   averaged over several frames with outliers rejected (`average_poses`).

Conventions: a pose is a 4x4 homogeneous matrix `T_a_b` mapping points in frame b to frame a;
lengths in metres, angles in radians, pixels as OpenCV expects (x right, y down).
This module knows nothing of PyBullet: images come in as numpy arrays, whatever rendered them.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from perception.atomic import CAMERA_CALIBRATION, write_bytes_atomically
from reasoning.errors import CurlbotError

__all__ = [
    "ARUCO_DICT",
    "CalibrationError",
    "CameraIntrinsics",
    "CameraCalibration",
    "IntrinsicsResult",
    "MarkerNotFound",
    "average_poses",
    "camera_pose_from_fiducials",
    "detect_markers",
    "find_color_blobs",
    "pixels_to_plane",
    "board_image",
    "calibrate_eye_to_hand",
    "calibrate_intrinsics",
    "charuco_board",
    "detect_board",
    "detect_marker_corners",
    "estimate_board_pose",
    "estimate_marker_pose",
    "marker_image",
    "marker_object_points",
    "pose_error",
    "undistorted_rays",
]

#: The marker dictionary used on the tool and the board (small, robust at low resolution).
ARUCO_DICT = cv2.aruco.DICT_4X4_50
CALIBRATION_FORMAT = 1


class CalibrationError(CurlbotError, ValueError):
    """Calibration is missing, stale or could not be computed."""


class MarkerNotFound(CurlbotError):
    """The requested marker is not visible, or its pose is implausible."""


# --------------------------------------------------------------------------------------------
# boards and markers


def _dictionary() -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(ARUCO_DICT)


def charuco_board(squares_x: int = 7, squares_y: int = 5, square_m: float = 0.04,
                  marker_m: float = 0.03) -> cv2.aruco.CharucoBoard:
    """A ChArUco board; sizes in metres. Marker ids start after the tool's (see `marker_image`)."""
    if not 0 < marker_m < square_m:
        raise CalibrationError(f"marker size {marker_m} m must be positive and below the square "
                               f"size {square_m} m")
    ids = np.arange(10, 10 + (squares_x * squares_y) // 2, dtype=np.int32)
    return cv2.aruco.CharucoBoard((squares_x, squares_y), square_m, marker_m, _dictionary(), ids)


def board_image(board: cv2.aruco.CharucoBoard, px_per_square: int = 80) -> np.ndarray:
    """The board as a grayscale image, one square = `px_per_square` pixels, no margin."""
    sx, sy = board.getChessboardSize()
    return board.generateImage((sx * px_per_square, sy * px_per_square), marginSize=0)


def marker_image(marker_id: int, px: int = 200, border_px: int = 20) -> np.ndarray:
    """One ArUco marker (grayscale) with a white quiet zone of `border_px` on each side."""
    inner = cv2.aruco.generateImageMarker(_dictionary(), marker_id, px - 2 * border_px)
    return cv2.copyMakeBorder(inner, border_px, border_px, border_px, border_px,
                              cv2.BORDER_CONSTANT, value=255)


# --------------------------------------------------------------------------------------------
# intrinsics


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: `K` 3x3 [px], distortion coefficients, image size [px]."""

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    def fingerprint(self) -> str:
        """A short hash of the camera settings a calibration was made for (size and K rounded)."""
        key = f"{self.width}x{self.height}:" + ",".join(f"{v:.1f}" for v in np.ravel(self.K))
        return hashlib.sha1(key.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class IntrinsicsResult:
    intrinsics: CameraIntrinsics
    rms_px: float          #: RMS reprojection error over all corners [px]
    images_used: int


def calibrate_intrinsics(images: Sequence[np.ndarray], board: cv2.aruco.CharucoBoard,
                         min_corners: int = 6, fix_distortion: bool = False) -> IntrinsicsResult:
    """Intrinsic calibration from ChArUco board images (grayscale or RGB arrays).

    `fix_distortion=True` fits K only (a simulated pinhole camera has no distortion, and fitting
    five coefficients to noise-free renders only costs accuracy on K).
    """
    detector = cv2.aruco.CharucoDetector(board)
    obj_pts, img_pts, size = [], [], None
    for image in images:
        gray = _gray(image)
        size = gray.shape[::-1]
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) < min_corners:
            continue
        obj, img = board.matchImagePoints(corners, ids)
        obj_pts.append(obj.astype(np.float32))
        img_pts.append(img.astype(np.float32))
    if len(obj_pts) < 3:
        raise CalibrationError(f"the board was found in {len(obj_pts)} of {len(images)} images; "
                               "intrinsic calibration needs at least 3 views with "
                               f"{min_corners}+ corners each")
    flags = 0
    if fix_distortion:
        flags = (cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
                 | cv2.CALIB_FIX_K3)
    rms, K, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None, flags=flags)
    intr = CameraIntrinsics(K=K, dist=dist.ravel(), width=int(size[0]), height=int(size[1]))
    return IntrinsicsResult(intrinsics=intr, rms_px=float(rms), images_used=len(obj_pts))


def _gray(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3].astype(np.uint8), cv2.COLOR_RGB2GRAY)
    return image.astype(np.uint8)


# --------------------------------------------------------------------------------------------
# marker pose


def detect_markers(image: np.ndarray) -> dict[int, np.ndarray]:
    """Every visible ArUco marker: id -> its four sub-pixel corners (4, 2) [px], in OpenCV's
    order (top-left, top-right, bottom-right, bottom-left of the printed marker)."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX  # sub-pixel corners: mm, not cm
    detector = cv2.aruco.ArucoDetector(_dictionary(), params)
    corners, ids, _ = detector.detectMarkers(_gray(image))
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2).astype(np.float64) for i, c in zip(ids.ravel(), corners)}


def detect_marker_corners(image: np.ndarray, marker_id: int) -> np.ndarray:
    """The four corners (4, 2) [px] of one marker (see `detect_markers`); `MarkerNotFound`
    naming the markers seen otherwise."""
    found = detect_markers(image)
    if marker_id not in found:
        raise MarkerNotFound(f"marker {marker_id} is not visible (markers seen: "
                             f"{sorted(found) or 'none'}); check the camera view and lighting")
    return found[marker_id]


def marker_object_points(marker_m: float) -> np.ndarray:
    """Corners (4, 3) [m] of a marker of side `marker_m` in its own frame (order as detected)."""
    h = marker_m / 2
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)


def estimate_marker_pose(image: np.ndarray, intrinsics: CameraIntrinsics, marker_id: int,
                         marker_m: float) -> np.ndarray:
    """`T_cam_marker` of one ArUco marker by PnP (IPPE square) on its four corners.

    The marker frame has its origin at the marker centre, x to the right of the printed
    marker, y up, z out of the printed face (OpenCV's convention).
    """
    c = detect_marker_corners(image, marker_id)
    obj = marker_object_points(marker_m)
    ok, rvec, tvec = cv2.solvePnP(obj, c, intrinsics.K, intrinsics.dist,
                                  flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok or tvec[2, 0] <= 0:
        raise MarkerNotFound(f"marker {marker_id}: PnP gave no plausible pose (depth "
                             f"{float(tvec[2, 0]):.3f} m); expected the marker in front of the camera")
    return _to_T(rvec, tvec)


def undistorted_rays(pixels: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Unit viewing rays (N, 3) in the camera frame through pixels (N, 2) [px]."""
    pts = cv2.undistortPoints(np.asarray(pixels, np.float64).reshape(-1, 1, 2), intrinsics.K,
                              intrinsics.dist).reshape(-1, 2)
    rays = np.hstack([pts, np.ones((len(pts), 1))])
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def camera_pose_from_fiducials(image: np.ndarray, intrinsics: CameraIntrinsics,
                               fiducials: dict[int, np.ndarray], marker_m: float,
                               min_markers: int = 2) -> np.ndarray:
    """`T_base_cam` of a fixed camera from surveyed markers (`fiducials`: id -> T_base_marker),
    by one PnP over the corners of every visible one (at least `min_markers`)."""
    found = detect_markers(image)
    use = [i for i in fiducials if i in found]
    if len(use) < min_markers:
        raise MarkerNotFound(f"{len(use)} of the fiducials {sorted(fiducials)} are visible "
                             f"(markers seen: {sorted(found) or 'none'}); need {min_markers} to "
                             "place the camera")
    obj_local = marker_object_points(marker_m)
    obj = np.vstack([(fiducials[i][:3, :3] @ obj_local.T).T + fiducials[i][:3, 3] for i in use])
    img = np.vstack([found[i] for i in use])
    ok, rvec, tvec = cv2.solvePnP(obj, img, intrinsics.K, intrinsics.dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise MarkerNotFound(f"PnP on fiducials {use} failed; expected a camera facing them")
    T_cam_base = _to_T(rvec, tvec)
    reproj, _ = cv2.projectPoints(obj, rvec, tvec, intrinsics.K, intrinsics.dist)
    err = float(np.sqrt(np.mean(np.sum((reproj.reshape(-1, 2) - img) ** 2, axis=1))))
    if err > 2.0:
        raise MarkerNotFound(f"fiducials {use}: reprojection error {err:.2f} px after PnP "
                             "(expected < 2 px); has a fiducial moved from its surveyed place?")
    return np.linalg.inv(T_cam_base)


def pixels_to_plane(pixels: np.ndarray, intrinsics: CameraIntrinsics, T_base_cam: np.ndarray,
                    z_m: float) -> np.ndarray:
    """Points (N, 3) [m] in the base frame where the viewing rays through `pixels` (N, 2) meet
    the horizontal plane z = `z_m`."""
    rays = undistorted_rays(pixels, intrinsics) @ T_base_cam[:3, :3].T
    origin = T_base_cam[:3, 3]
    if np.any(np.abs(rays[:, 2]) < 1e-9):
        raise CalibrationError("a viewing ray is parallel to the plane; expected a camera looking at it")
    lam = (z_m - origin[2]) / rays[:, 2]
    return origin + lam[:, None] * rays


def find_color_blobs(image: np.ndarray, rgb: Sequence[float], hue_tol_deg: float = 12.0,
                     min_saturation: float = 0.5, min_area_px: int = 20,
                     top_face_fraction: float = 0.9) -> list[tuple[np.ndarray, int]]:
    """Centroids (x, y) [px] and areas of the blobs of one colour (rgb in [0, 1]), largest first.

    Only the brightest pixels of each blob (value >= `top_face_fraction` of its maximum) make
    the centroid: seen from above, a cube's lit top face is brighter than its shaded sides,
    whose projection would otherwise bias the centre away from the camera axis.
    """
    hsv = cv2.cvtColor(np.asarray(image)[..., :3].astype(np.uint8), cv2.COLOR_RGB2HSV).astype(float)
    want = cv2.cvtColor(np.uint8([[np.clip(np.asarray(rgb) * 255, 0, 255)]]), cv2.COLOR_RGB2HSV)[0, 0]
    dh = np.abs(hsv[..., 0] - float(want[0]))
    dh = np.minimum(dh, 180 - dh) * 2.0            # OpenCV hue is degrees / 2
    mask = ((dh <= hue_tol_deg) & (hsv[..., 1] >= min_saturation * 255) & (hsv[..., 2] > 40)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    blobs = []
    for k in range(1, n):
        area = int(stats[k, cv2.CC_STAT_AREA])
        if area < min_area_px:
            continue
        ys, xs = np.nonzero(labels == k)
        v = hsv[ys, xs, 2]
        top = v >= top_face_fraction * v.max()
        blobs.append((np.array([xs[top].mean(), ys[top].mean()]), area))
    return sorted(blobs, key=lambda b: -b[1])


def detect_board(image: np.ndarray, board: cv2.aruco.CharucoBoard,
                 min_corners: int = 6) -> tuple[np.ndarray, np.ndarray] | None:
    """ChArUco corners as (object points (N, 3) [m], image points (N, 2) [px]), or None when
    fewer than `min_corners` are seen."""
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(_gray(image))
    if ids is None or len(ids) < min_corners:
        return None
    obj, img = board.matchImagePoints(corners, ids)
    return obj.reshape(-1, 3).astype(np.float64), img.reshape(-1, 2).astype(np.float64)


def estimate_board_pose(obj_pts: np.ndarray, img_pts: np.ndarray,
                        intrinsics: CameraIntrinsics) -> np.ndarray:
    """`T_cam_board` by iterative PnP on matched ChArUco corners."""
    ok, rvec, tvec = cv2.solvePnP(obj_pts, img_pts, intrinsics.K, intrinsics.dist,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok or tvec[2, 0] <= 0:
        raise CalibrationError(f"board PnP failed (ok={ok}, depth {float(tvec[2, 0]):.3f} m); "
                               "expected the board in front of the camera")
    return _to_T(rvec, tvec)


def _to_T(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))[0]
    T[:3, 3] = np.ravel(tvec)
    return T


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position error [m], rotation error [rad]) between two poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    return dp, _rotation_angle(T_a[:3, :3].T @ T_b[:3, :3])


def average_poses(poses: Sequence[np.ndarray], max_position_dev_m: float = 0.005,
                  max_rotation_dev_rad: float = np.deg2rad(5.0), min_inliers: int = 2) -> np.ndarray:
    """Robust mean of several pose estimates: outliers far from the element-wise median rejected.

    Position: mean of inliers. Rotation: the chordal L2 mean (SVD projection of the summed
    rotation matrices), adequate for the small spread of repeated estimates.
    """
    if not poses:
        raise MarkerNotFound("no pose estimates to average; expected at least one frame with the marker")
    P = np.stack(poses)
    p_med = np.median(P[:, :3, 3], axis=0)
    R_ref = _project_rotation(np.median(P[:, :3, :3], axis=0))
    inl = [T for T in P
           if np.linalg.norm(T[:3, 3] - p_med) <= max_position_dev_m
           and _rotation_angle(R_ref.T @ T[:3, :3]) <= max_rotation_dev_rad]
    need = min(min_inliers, len(P))
    if len(inl) < need:
        raise MarkerNotFound(f"only {len(inl)} of {len(P)} pose estimates agree within "
                             f"{max_position_dev_m * 1e3:.1f} mm / "
                             f"{np.rad2deg(max_rotation_dev_rad):.1f} deg; the marker pose is "
                             f"implausible (need {need})")
    out = np.eye(4)
    out[:3, 3] = np.mean([T[:3, 3] for T in inl], axis=0)
    out[:3, :3] = _project_rotation(np.sum([T[:3, :3] for T in inl], axis=0))
    return out


def _project_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


# --------------------------------------------------------------------------------------------
# extrinsics


def calibrate_eye_to_hand(T_base_gripper: Sequence[np.ndarray],
                          T_cam_target: Sequence[np.ndarray]) -> np.ndarray:
    """`T_base_cam` for a fixed camera watching a target carried by the robot.

    OpenCV's `calibrateHandEye` solves eye-in-hand; its documented eye-to-hand use is to pass
    the inverse robot poses (`T_gripper_base`), which makes its answer `T_base_cam`.
    """
    if len(T_base_gripper) != len(T_cam_target) or len(T_base_gripper) < 3:
        raise CalibrationError(f"hand-eye calibration needs >= 3 paired poses; got "
                               f"{len(T_base_gripper)} robot and {len(T_cam_target)} camera poses")
    inv = [np.linalg.inv(T) for T in T_base_gripper]
    R, t = cv2.calibrateHandEye([T[:3, :3] for T in inv], [T[:3, 3] for T in inv],
                                [T[:3, :3] for T in T_cam_target], [T[:3, 3] for T in T_cam_target],
                                method=cv2.CALIB_HAND_EYE_PARK)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


# --------------------------------------------------------------------------------------------
# the calibration file


@dataclass(frozen=True)
class CameraCalibration:
    """Intrinsics plus `T_base_cam`, saved together; refused when the camera settings changed."""

    intrinsics: CameraIntrinsics
    T_base_cam: np.ndarray
    rms_px: float = float("nan")
    notes: dict = field(default_factory=dict)

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (a crash mid-write leaves any previous file intact); a file at `path`
        that is not a calibration is refused (`perception.atomic.check_replaceable`)."""
        path = Path(path)
        doc = {
            "format": CALIBRATION_FORMAT,
            "K": self.intrinsics.K.tolist(), "dist": np.ravel(self.intrinsics.dist).tolist(),
            "width": self.intrinsics.width, "height": self.intrinsics.height,
            "fingerprint": self.intrinsics.fingerprint(),
            "T_base_cam": np.asarray(self.T_base_cam).tolist(), "rms_px": self.rms_px,
            "notes": self.notes,
        }
        return write_bytes_atomically(path, json.dumps(doc, indent=2).encode(), CAMERA_CALIBRATION)

    @classmethod
    def load(cls, path: str | os.PathLike, expect: CameraIntrinsics | None = None,
             tolerance: float = 0.02) -> "CameraCalibration":
        """Read a calibration; with `expect` (the camera's current nominal settings), refuse a
        stale file: other image size, or a focal length off by more than `tolerance`."""
        path = Path(path)
        if not path.exists():
            raise CalibrationError(f"no camera calibration at {path}; run `curlbot calibrate` first")
        try:
            doc = json.loads(path.read_text())
            intr = CameraIntrinsics(K=np.array(doc["K"], float), dist=np.array(doc["dist"], float),
                                    width=int(doc["width"]), height=int(doc["height"]))
            T = np.array(doc["T_base_cam"], float)
        except (ValueError, KeyError, TypeError) as exc:
            raise CalibrationError(f"camera calibration {path} is unreadable ({exc}); recalibrate") from exc
        if doc.get("format") != CALIBRATION_FORMAT:
            raise CalibrationError(f"camera calibration {path} has format {doc.get('format')!r}; "
                                   f"expected {CALIBRATION_FORMAT}")
        if T.shape != (4, 4):
            raise CalibrationError(f"camera calibration {path}: T_base_cam has shape {T.shape}; expected 4x4")
        if expect is not None:
            if (expect.width, expect.height) != (intr.width, intr.height):
                raise CalibrationError(
                    f"camera calibration {path} is stale: made for {intr.width}x{intr.height}, "
                    f"camera now {expect.width}x{expect.height}; recalibrate")
            f_old, f_new = intr.K[0, 0], expect.K[0, 0]
            if abs(f_old - f_new) > tolerance * f_new:
                raise CalibrationError(
                    f"camera calibration {path} is stale: focal length {f_old:.1f} px, camera "
                    f"now {f_new:.1f} px (tolerance {tolerance:.0%}); recalibrate")
        return cls(intrinsics=intr, T_base_cam=T, rms_px=float(doc.get("rms_px", "nan")),
                   notes=doc.get("notes", {}))
