"""The real cell's file (issue 16): one TOML file describes a real UR5 cell; template
`policies/configs/real_ur5.toml`, sections in docs/real_cell.md.

`load_real_cell(path)` reads it into a `RealCellConfig` (where things are, what the planner
assumes, what the lane camera needs, one section per device: `robots.real.config.DevicesConfig`);
an unknown section or a key in the wrong section is refused with the valid ones listed.
`store_release_latency` / `calibrate_latency_into` write the gripper's measured release latency
into it. `robots.real.cell` re-exports all of these.
"""

from __future__ import annotations

import dataclasses
import math
import re
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reasoning.config_file import read_toml
from reasoning.errors import ConfigError
from robots.cell import VIEW_CLEAR_Q, LaneView, NoiseModel, SwipeSettings, ToolGeometry
from robots.real.config import DEVICE_SECTIONS, DevicesConfig

__all__ = ["ALL_SECTIONS", "CELL_SECTIONS", "SWIPE_SETTING_FIELDS", "DEFAULT_COLORS", "DEFAULT_REAL_CELL", "RealCellConfig", "VIEW_CLEAR_Q",
           "calibrate_latency_into", "load_real_cell", "store_release_latency"]

DEFAULT_REAL_CELL = Path(__file__).resolve().parents[2] / "policies" / "configs" / "real_ur5.toml"


#: Block colours the lane camera looks for (rgb in [0, 1]): a blue, b red, as in the simulated cell.
DEFAULT_COLORS = {"a": (0.1, 0.3, 0.9), "b": (0.8, 0.1, 0.1)}


# ============================================================================ the cell file
@dataclass(frozen=True)
class RealCellConfig:
    """A real cell, all in the robot's base frame (URDF `base_link`), SI units. See the template
    `policies/configs/real_ur5.toml` (and docs/real_cell.md) for what each field means and where to
    measure it. `devices`, `noise`, `lane_view`, `colors` come from their own sections; `path` is the
    file it was read from (relative file names in it are relative to its folder)."""

    # [robot]
    host: str = "192.168.1.10"
    tcp_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.14)
    jaw_tcp_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.035)
    camera_calibration: str = "curlbot_camera.json"
    reduced_speed: bool = False
    reduced_speed_fraction: float = 0.10
    # [tool]
    tool_marker_id: int = 7
    tool_marker_m: float = 0.03375
    tool_pad_below_marker_m: float = 0.102
    tool_top_height_m: float | None = 0.202
    tool_stand_xy_m: tuple[float, float] = (0.30, 0.0)
    tool_pad_height_m: float = 0.10
    # [swipe]
    swipe_start_xy_m: tuple[float, float] = (0.30, -0.37)
    swipe_direction: tuple[float, float] = (1.0, 0.0)
    surface_z_m: float = 0.01
    approach_m: float = SwipeSettings.approach_m
    search_m: float = SwipeSettings.search_m
    probe_speed_mps: float = SwipeSettings.probe_mps
    swipe_speed_mps: float = SwipeSettings.speed_mps
    swipe_accel_mps2: float = SwipeSettings.accel_mps2
    swipe_distance_m: float = SwipeSettings.distance_m
    sound_offset_m: float = SwipeSettings.sound_offset_m
    contact_threshold_n: float = 1.0
    force_limit_n: float = SwipeSettings.force_limit_n
    # [patch]
    patch_center_xy_m: tuple[float, float] = (0.45, -0.35)
    patch_size_xy_m: tuple[float, float] = (0.40, 0.30)
    # [lane]
    lane_y_m: float = 0.35
    lane_start_x_m: float = 0.25
    lane_end_x_m: float = 1.45
    grasp_x_m: float = 0.28
    block_center_z_m: float = 0.03
    block_size_m: float = 0.04
    grasp_above_center_m: float = 0.012
    tee_x_m: float = 0.50
    house_radius_m: float = 0.04
    release_accel_mps2: float = 15.0
    release_cruise_m: float = 0.005
    max_release_speed_mps: float = 1.5
    # [moves]
    move_speed_mps: float = 0.25
    move_accel_mps2: float = 0.5
    lift_m: float = 0.08
    view_clear_q_rad: tuple[float, ...] = VIEW_CLEAR_Q
    # other sections
    devices: DevicesConfig = field(default_factory=DevicesConfig)
    noise: NoiseModel = field(default_factory=NoiseModel)
    lane_view: dict | None = None
    colors: dict = field(default_factory=lambda: dict(DEFAULT_COLORS))
    path: str | None = None

    def validated(self) -> "RealCellConfig":
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            values = v if isinstance(v, tuple) else (v,)
            if any(isinstance(x, float) and not math.isfinite(x) for x in values):
                raise ConfigError(f"real cell: {f.name} = {v!r}; expected finite numbers")
        for name in ("move_speed_mps", "move_accel_mps2", "probe_speed_mps", "swipe_speed_mps",
                     "swipe_accel_mps2", "swipe_distance_m", "contact_threshold_n", "force_limit_n",
                     "release_accel_mps2", "tool_marker_m", "block_size_m", "max_release_speed_mps"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"real cell: {name} = {getattr(self, name)!r}; expected > 0")
        if not self.contact_threshold_n < self.force_limit_n:
            raise ConfigError(f"real cell: contact_threshold_n {self.contact_threshold_n} N must be "
                              f"below force_limit_n {self.force_limit_n} N")
        if np.linalg.norm(self.swipe_direction) < 1e-9:
            raise ConfigError("real cell: swipe_direction is zero; expected a direction in the table plane")
        if not 0 < self.reduced_speed_fraction <= 0.25:
            raise ConfigError(f"real cell: reduced_speed_fraction = {self.reduced_speed_fraction!r}; "
                              "expected 0 < f <= 0.25 (set-up speed, e.g. 0.10)")
        if len(self.view_clear_q_rad) != 6:
            raise ConfigError(f"real cell: view_clear_q_rad has {len(self.view_clear_q_rad)} values; expected 6 joints")
        lat = self.devices.gripper.release_latency_s
        if lat is not None and not (math.isfinite(lat) and 0 <= lat < 0.5):
            raise ConfigError(f"[gripper] release_latency_s = {lat!r} s; expected a measured value in [0, 0.5) s "
                              "(robots.real.gripper.calibrate_release_latency)")
        return self

    # -- derived
    @property
    def folder(self) -> Path:
        return Path(self.path).parent if self.path else Path.cwd()

    def resolve(self, name: str) -> Path:
        """A file named in the cell file: absolute, or relative to the cell file's folder."""
        p = Path(name)
        return p if p.is_absolute() else self.folder / p

    @property
    def calibration_path(self) -> Path:
        return self.resolve(self.camera_calibration)

    @property
    def release_latency_s(self) -> float | None:
        return self.devices.gripper.release_latency_s

    def tool_geometry(self) -> ToolGeometry:
        return ToolGeometry(marker_id=int(self.tool_marker_id), marker_m=float(self.tool_marker_m),
                            pad_below_marker_m=float(self.tool_pad_below_marker_m),
                            top_height_m=None if self.tool_top_height_m is None else float(self.tool_top_height_m))

    def swipe_settings(self) -> SwipeSettings:
        """The `[swipe]` section's motion settings: what the job, `curlbot record` and the dry run swipe with."""
        return SwipeSettings(speed_mps=float(self.swipe_speed_mps), accel_mps2=float(self.swipe_accel_mps2),
                             distance_m=float(self.swipe_distance_m), approach_m=float(self.approach_m),
                             search_m=float(self.search_m), probe_mps=float(self.probe_speed_mps),
                             sound_offset_m=float(self.sound_offset_m), force_limit_n=float(self.force_limit_n),
                             threshold_n=float(self.contact_threshold_n))

    def sheet(self, block_size_m: float | None = None):
        """The lane as the decisions see it (`reasoning.shots.Sheet`), from the cell file alone."""
        from reasoning.shots import Sheet

        return Sheet(lane_start_m=self.lane_start_x_m, lane_end_m=self.lane_end_x_m, start_m=self.grasp_x_m,
                     tee_m=self.tee_x_m, house_radius_m=self.house_radius_m,
                     block_size_m=float(block_size_m if block_size_m is not None else self.block_size_m))

    def make_lane_view(self) -> LaneView:
        """The `LaneView` of the `[lane_view]` section (ConfigError naming what is missing)."""
        lv = self.lane_view
        if not lv:
            raise ConfigError(f"{self.path or 'real cell'}: no [lane_view] section: the lane camera's intrinsics "
                              "(K, dist, width_px, height_px, from `curlbot calibrate` on the lane camera) and the "
                              "surveyed fiducials ([lane_view.fiducials] id = 4x4 pose) are needed to measure stops")
        missing = [k for k in ("K", "width_px", "height_px", "fiducial_marker_m") if k not in lv]
        if missing or not lv.get("fiducials"):
            raise ConfigError(f"[lane_view]: missing {missing + ([] if lv.get('fiducials') else ['fiducials'])}")
        K = np.asarray(lv["K"], float)
        if K.shape != (3, 3):
            raise ConfigError(f"[lane_view] K has shape {K.shape}; expected 3x3")
        poses = {}
        for key, T in lv["fiducials"].items():
            T = np.asarray(T, float)
            if T.shape != (4, 4):
                raise ConfigError(f"[lane_view.fiducials] {key}: shape {T.shape}; expected a 4x4 pose")
            poses[int(key)] = T
        return LaneView(K=K, dist=np.asarray(lv.get("dist", [0.0] * 5), float), width_px=int(lv["width_px"]),
                        height_px=int(lv["height_px"]), fiducial_poses=poses,
                        fiducial_marker_m=float(lv["fiducial_marker_m"]),
                        block_top_z_m=float(lv.get("block_top_z_m", self.block_center_z_m + self.block_size_m / 2)),
                        lane_y_m=float(self.lane_y_m))


#: Which keys each plain section of the cell file holds (the file key -> the config field).
CELL_SECTIONS: dict[str, dict[str, str]] = {
    "robot": {"host": "host", "tcp_offset_m": "tcp_offset_m", "jaw_tcp_offset_m": "jaw_tcp_offset_m",
              "camera_calibration": "camera_calibration", "reduced_speed": "reduced_speed",
              "reduced_speed_fraction": "reduced_speed_fraction"},
    "tool": {"tool_marker_id": "tool_marker_id", "tool_marker_m": "tool_marker_m",
             "pad_below_marker_m": "tool_pad_below_marker_m", "top_height_m": "tool_top_height_m",
             "tool_stand_xy_m": "tool_stand_xy_m", "tool_pad_height_m": "tool_pad_height_m"},
    "swipe": {k: k for k in ("swipe_start_xy_m", "swipe_direction", "surface_z_m", "approach_m", "search_m",
                             "probe_speed_mps", "swipe_speed_mps", "swipe_accel_mps2", "swipe_distance_m",
                             "sound_offset_m", "contact_threshold_n", "force_limit_n")},
    "patch": {"center_xy_m": "patch_center_xy_m", "size_xy_m": "patch_size_xy_m"},
    "lane": {k: k for k in ("lane_y_m", "lane_start_x_m", "lane_end_x_m", "grasp_x_m", "block_center_z_m",
                            "block_size_m", "grasp_above_center_m", "tee_x_m", "house_radius_m",
                            "release_accel_mps2", "release_cruise_m", "max_release_speed_mps")},
    "moves": {k: k for k in ("move_speed_mps", "move_accel_mps2", "lift_m", "view_clear_q_rad")},
}
#: Which `RealCellConfig` field gives each `SwipeSettings` field (`RealCellConfig.swipe_settings`):
#: where a swipe setting of the real job comes from (`curlbot curl --print-config`).
SWIPE_SETTING_FIELDS: dict[str, str] = {
    "speed_mps": "swipe_speed_mps", "accel_mps2": "swipe_accel_mps2", "distance_m": "swipe_distance_m",
    "approach_m": "approach_m", "search_m": "search_m", "probe_mps": "probe_speed_mps",
    "sound_offset_m": "sound_offset_m", "force_limit_n": "force_limit_n", "threshold_n": "contact_threshold_n"}
_LANE_VIEW_KEYS = ("K", "dist", "width_px", "height_px", "fiducial_marker_m", "block_top_z_m", "fiducials", "colors")
ALL_SECTIONS = tuple(CELL_SECTIONS) + ("noise", "lane_view") + DEVICE_SECTIONS


def _value(v):
    if isinstance(v, list):
        return tuple(float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in v)
    return v


def load_real_cell(path: str | Path | None = None, **overrides) -> RealCellConfig:
    """Read a cell file (default: the template). An unknown section or key is refused, naming the
    valid ones. `overrides` replace fields after reading (e.g. host=..., reduced_speed=True)."""
    path = Path(path) if path is not None else DEFAULT_REAL_CELL
    if not path.exists():
        raise ConfigError(f"no real-cell file at {path}; copy {DEFAULT_REAL_CELL} and edit it")
    raw = read_toml(path, "real-cell file")
    unknown = sorted(k for k in raw if k not in ALL_SECTIONS)
    if unknown:
        raise ConfigError(f"{path}: unknown sections or top-level keys {unknown}; valid sections: "
                          f"{list(ALL_SECTIONS)}")
    kw: dict[str, Any] = {}
    for section, keys in CELL_SECTIONS.items():
        table = raw.get(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: [{section}] must be a table")
        bad = sorted(set(table) - set(keys))
        if bad:
            raise ConfigError(f"{path}: [{section}]: unknown keys {bad}; known: {sorted(keys)}")
        kw.update({keys[k]: _value(v) for k, v in table.items()})
    noise_raw = dict(raw.get("noise", {}))
    known = {f.name for f in dataclasses.fields(NoiseModel)}
    bad = sorted(set(noise_raw) - known)
    if bad:
        raise ConfigError(f"{path}: [noise]: unknown keys {bad}; known: {sorted(known)}")
    lane_view = dict(raw["lane_view"]) if "lane_view" in raw else None
    colors = dict(DEFAULT_COLORS)
    if lane_view is not None:
        bad = sorted(set(lane_view) - set(_LANE_VIEW_KEYS))
        if bad:
            raise ConfigError(f"{path}: [lane_view]: unknown keys {bad}; known: {sorted(_LANE_VIEW_KEYS)}")
        colors.update({k: tuple(float(c) for c in v) for k, v in lane_view.pop("colors", {}).items()})
    host = overrides.get("host") or kw.get("host") or RealCellConfig.host
    devices = DevicesConfig.from_mapping({k: raw[k] for k in DEVICE_SECTIONS if k in raw}, robot_host=host)
    cfg = RealCellConfig(**kw, devices=devices, noise=NoiseModel(**noise_raw), lane_view=lane_view,
                         colors=colors, path=str(path))
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if overrides:
        cfg = dataclasses.replace(cfg, **overrides)
    return cfg.validated()


def store_release_latency(path: str | Path, latency_s: float) -> None:
    """Write `release_latency_s = <latency_s>` into the cell file's `[gripper]` section (replacing
    a previous value, adding the section when missing); the rest of the file is kept as written.
    The value is what `robots.real.gripper.calibrate_release_latency(...).release_latency_s` measured."""
    if not (math.isfinite(latency_s) and 0 <= latency_s < 0.5):
        raise ConfigError(f"release latency {latency_s!r} s is not a plausible measurement (0-0.5 s)")
    path = Path(path)
    text = path.read_text()
    line = f"release_latency_s = {latency_s:.4f}             # measured by calibrate_release_latency"
    lines = text.splitlines()
    start = next((i for i, s in enumerate(lines) if re.match(r"\s*\[gripper\]\s*(#.*)?$", s)), None)
    if start is None:
        lines += ["", "[gripper]", line]
    else:
        end = next((i for i in range(start + 1, len(lines)) if re.match(r"\s*\[", lines[i])), len(lines))
        hit = next((i for i in range(start + 1, end) if re.match(r"\s*release_latency_s\s*=", lines[i])), None)
        if hit is None:
            lines.insert(start + 1, line)
        else:
            lines[hit] = line
    new = "\n".join(lines) + "\n"
    tomllib.loads(new)   # still valid TOML
    # atomically: a temporary file beside it renamed over it, so a crash never leaves half a cell file
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(new)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def calibrate_latency_into(path: str | Path, trials: int = 5, gripper=None):
    """The release-latency calibration of the cell file's gripper, stored in its `[gripper]`
    section (`store_release_latency`): put a block between the open jaws first. `gripper`: an
    already connected one (default: the cell file's, connected here; a `ur_digital_out` gripper
    needs its object input and the receive interface, so pass it in). Returns the `ReleaseLatency`."""
    from robots.real.gripper import calibrate_release_latency, make_gripper

    cfg = load_real_cell(path)
    g = gripper if gripper is not None else make_gripper(cfg.devices.gripper)
    try:
        res = calibrate_release_latency(g, trials=trials)
    finally:
        if gripper is None and hasattr(g, "close_connection"):
            g.close_connection()
    store_release_latency(path, res.release_latency_s)
    return res
