"""Turn what the simulated robot did during a swipe into a perception `Recording`.

One function, `recording_from_swipe`, serves both the bulk generator (nominal kinematics plus
perturbations, `policies/bulk.py`) and the full simulation (the PyBullet arm's logged TCP path
and contact force, via `recording_from_swipe_log`), so the two produce the same kind of data
from the same signal model (`robots/sim/sensors.py`; seed 001, Sec. IV-A and Appendix A).
`nominal_swipe` builds the paper's swipe kinematics (0.25 m/s, 1.2 m/s^2, 0.3 m) with the press
before it: the tool is lowered until the XELA normal force passes its threshold, through the
surface's compliance, so a soft surface takes longer to load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from perception.recording import Recording, Signal
from reasoning.errors import ConfigError
from robots.planning import trapezoid_profile
from robots.sim.sensors import (SIGNAL_MODEL_VERSION, OptoForceConfig, SensorStreams, XelaSoundTool,
                                effective_stiffness_n_per_m, optoforce_lateral, pressure_procedure, synthesize)
from robots.sim.surfaces import Surface, get_surface

__all__ = [
    "SWIPE_SPEED_MPS",
    "SWIPE_ACCEL_MPS2",
    "SWIPE_DISTANCE_M",
    "NominalSwipe",
    "nominal_swipe",
    "recording_from_streams",
    "recording_from_swipe",
    "recording_from_swipe_log",
    "kerzel_recording",
]

#: The paper's fixed swipe parameters (seed 001, Appendix A).
SWIPE_SPEED_MPS = 0.25
SWIPE_ACCEL_MPS2 = 1.2
SWIPE_DISTANCE_M = 0.3

DEFAULT_MODALITIES = ("sound", "accel", "friction", "normal")


@dataclass
class NominalSwipe:
    """Time stamps [s], contact-point positions (N, 3) [m] and normal force [N] of a swipe."""

    t_s: np.ndarray
    positions_m: np.ndarray
    normal_force_n: np.ndarray
    speed_mps: float
    press_n: float
    t_slide_start_s: float
    t_slide_end_s: float


def nominal_swipe(surface: Surface, *, speed_mps: float = SWIPE_SPEED_MPS, accel_mps2: float = SWIPE_ACCEL_MPS2,
                  distance_m: float = SWIPE_DISTANCE_M, press_n: float = 2.0, start_m=(0.0, 0.0),
                  direction_rad: float = 0.0, approach_mps: float = 0.01, dwell_s: float = 0.05,
                  height_error_m: float = 0.0, tilt_rad: float = 0.0, skin_stiffness_n_per_m: float = 5e3,
                  rate_hz: float = 500.0, tail_s: float = 0.05) -> NominalSwipe:
    """The press-then-slide kinematics of one swipe, sampled at `rate_hz` [Hz].

    Press: the tool descends at `approach_mps` [m/s]; force = series stiffness of skin and
    surface x indentation, until `press_n` [N] is reached; then `dwell_s` [s] still. Slide: a
    trapezoid of `distance_m` at `speed_mps` / `accel_mps2` along `direction_rad`; the press
    depth is held by the robot, so a constant height error `height_error_m` [m] and a surface
    tilt `tilt_rad` [rad] along the path change the force by the stiffness times the error.
    """
    if press_n < 0 or approach_mps <= 0 or rate_hz <= 0:
        raise ConfigError(f"press {press_n} N, approach {approach_mps} m/s, rate {rate_hz} Hz; "
                          "expected press >= 0 and positive approach speed and rate")
    k = effective_stiffness_n_per_m(surface.stiffness_n_per_m, skin_stiffness_n_per_m)
    depth_m = press_n / k
    t_press = depth_m / approach_mps
    t_lead = 0.02  # a little air before the touch: a recording starts before contact
    prof = trapezoid_profile(distance_m, speed_mps, accel_mps2, 1.0 / rate_hz)
    t0 = t_lead + t_press + dwell_s
    T = t0 + prof.duration_s + tail_s
    t = np.arange(int(np.floor(T * rate_hz)) + 1) / rate_hz
    s, _, _ = prof.at(t - t0)
    s = np.where(t < t0, 0.0, s)
    d = np.clip((t - t_lead) * approach_mps, 0.0, depth_m)
    depth = d + height_error_m * (t >= t0) + np.tan(tilt_rad) * s
    force = k * np.maximum(depth, 0.0)
    c, sn = np.cos(direction_rad), np.sin(direction_rad)
    pos = np.stack([start_m[0] + c * s, start_m[1] + sn * s, np.zeros_like(s)], axis=1)
    return NominalSwipe(t, pos, force, float(prof.peak_speed_mps), float(press_n), float(t0),
                        float(t0 + prof.duration_s))


def recording_from_streams(out: SensorStreams, surface: Surface, *, seed: int, source: str,
                           speed_mps: float | None = None, force_n: float | None = None,
                           modalities: Sequence[str] = DEFAULT_MODALITIES, tool: str = "xela-sound(sim)",
                           extra: dict[str, Any] | None = None) -> Recording:
    """Wrap a `SensorStreams` into a `Recording` (SI inside), flagged when there was no contact."""
    missing = [m for m in modalities if m not in out.streams]
    if missing:
        raise ConfigError(f"modalities {missing} were not synthesised; available: {sorted(out.streams)}")
    signals = {m: Signal(np.asarray(out.streams[m].data, dtype=float), float(out.streams[m].rate_hz),
                         out.streams[m].unit) for m in modalities}
    info = {"material": surface.name, "surface_source": surface.source, "signal_model": SIGNAL_MODEL_VERSION}
    if out.raw:
        info["xela_normal_counts_max"] = float(np.max(out.raw["normal"]))
        info["xela_friction_counts_range"] = [float(np.min(out.raw["friction"])), float(np.max(out.raw["friction"]))]
    info.update(extra or {})
    return Recording(signals=signals, surface=surface.name, category=surface.category, tool=tool,
                     speed_mps=speed_mps, force_n=force_n, seed=int(seed), source=source,
                     contact=bool(out.contact), extra=info)


def recording_from_swipe(surface: Surface | str, t_s, positions_m, normal_force_n, *, seed: int,
                         tool: XelaSoundTool | None = None, source: str = "sim",
                         modalities: Sequence[str] = DEFAULT_MODALITIES, patch_origin_m=(0.0, 0.0),
                         speed_mps: float | None = None, force_n: float | None = None,
                         extra: dict[str, Any] | None = None) -> Recording:
    """A `Recording` of a swipe over `surface` from the robot's motion and contact.

    t_s [s] (N,); positions_m: contact-point path (N, 3) [m]; normal_force_n: contact normal
    force [N] (N,). Modalities "sound" [Pa] (44.1 kHz), "accel" [m/s^2] (10 kHz), "friction" and
    "normal" [N] (XELA counts converted once). No contact -> `contact=False` on the recording.
    """
    surface = get_surface(surface) if isinstance(surface, str) else surface
    out = synthesize(surface, t_s, positions_m, normal_force_n, tool=tool, seed=seed, patch_origin_m=patch_origin_m)
    if speed_mps is None:
        p = np.asarray(positions_m, dtype=float)
        p = p[:, None] if p.ndim == 1 else p
        v = np.linalg.norm(np.gradient(p[:, :2] if p.shape[1] > 1 else p, np.asarray(t_s, float), axis=0), axis=1)
        speed_mps = float(np.percentile(v, 90))
    if force_n is None:
        fn = np.asarray(normal_force_n, dtype=float)
        force_n = float(np.median(fn[fn > 0.05])) if np.any(fn > 0.05) else 0.0
    return recording_from_streams(out, surface, seed=seed, source=source, speed_mps=speed_mps, force_n=force_n,
                                  modalities=modalities, extra=extra)


def _field(log: Any, names: Sequence[str]):
    for n in names:
        if hasattr(log, n):
            return getattr(log, n)
    raise ConfigError(f"swipe log {type(log).__name__} has none of the fields {list(names)}")


def recording_from_swipe_log(log: Any, surface: Surface | str, seed: int, *, tool: XelaSoundTool | None = None,
                             modalities: Sequence[str] = DEFAULT_MODALITIES,
                             patch_origin_m=(0.0, 0.0)) -> Recording:
    """A `Recording` from a full-simulation `robots.interface.SwipeLog` (SimUR5.swipe): the arm's
    measured TCP path and PyBullet's measured contact wrench drive the same signal model as the
    bulk data.

    Reads `t_s` [s], `positions_m` (or `T_tcp` (N, 4, 4)) [m], `wrench` (N, 6) [N] (the force the
    environment exerts on the tool, base frame) projected on the log's surface `normal` (default
    +z), zeroed where the log's `contact` is False. `patch_origin_m`: the patch centre (x, y) [m]
    in the base frame, so that "where on the patch" means the same as in the bulk generator.
    """
    t = np.asarray(_field(log, ("t_s", "time_s")), dtype=float)
    if hasattr(log, "positions_m"):
        pos = np.asarray(log.positions_m, dtype=float)
    else:
        pos = np.asarray(_field(log, ("T_tcp", "tcp_poses")), dtype=float)[:, :3, 3]
    wrench = np.asarray(_field(log, ("wrench", "contact_wrench")), dtype=float)
    normal = np.asarray(getattr(log, "normal", (0.0, 0.0, 1.0)), dtype=float)
    fn = np.maximum(wrench[:, :3] @ (normal / np.linalg.norm(normal)), 0.0)
    if hasattr(log, "contact"):
        fn = fn * np.asarray(log.contact, dtype=bool)
    speed = getattr(log, "speed_mps", None)
    return recording_from_swipe(surface, t, pos, fn, seed=seed, tool=tool, source="sim-ur5", modalities=modalities,
                                patch_origin_m=patch_origin_m, speed_mps=speed,
                                extra={"swipe_log_source": str(getattr(log, "source", "unknown"))})


def kerzel_recording(surface: Surface | str, seed: int, *, sensor: OptoForceConfig | None = None,
                     duration_s: float = 3.0, radius_m: float = 0.04, press_n: float = 0.625,
                     press_speed_mps: float = 2e-3) -> Recording:
    """Kerzel's two haptic exploratory procedures on `surface` (seed 000, Sec. IV-C).

    Pressure HEP: lowered at `press_speed_mps` until `press_n`; its trace is modality
    "pressure" [N] and the compliance measure (N/s, the paper's quotient) goes to
    `extra["compliance_n_per_s"]`. Lateral-motion HEP: pressed to the same threshold, then a
    semi-circle of `radius_m` in `duration_s` sampled at 100 Hz (300 samples over 3 s), the
    Euclidean norm of the 3-axis force is modality "force_norm" [N].
    """
    surface = get_surface(surface) if isinstance(surface, str) else surface
    sensor = sensor or OptoForceConfig()
    rng = np.random.default_rng(seed)
    pressure = pressure_procedure(surface, sensor=sensor, press_speed_mps=press_speed_mps, threshold_n=press_n,
                                  seed=int(rng.integers(2**31 - 1)))
    rate = 1000.0
    t = np.arange(int(duration_s * rate) + 1) / rate
    # smooth start and stop (cosine ramp of the angle) over a semi-circle
    phi = np.pi * (0.5 - 0.5 * np.cos(np.pi * t / duration_s))
    x0, y0 = rng.uniform(-0.02, 0.02, 2)
    pos = np.stack([x0 + radius_m * np.cos(phi), y0 + radius_m * np.sin(phi), np.zeros_like(t)], axis=1)
    # the pressure-feedback start of the lateral HEP: the same force throughout (+-3 % servo error)
    fn = press_n * (1.0 + 0.03 * np.sin(2 * np.pi * t / duration_s + rng.uniform(0, 2 * np.pi)))
    out = optoforce_lateral(surface, t, pos, fn, sensor=sensor, seed=int(rng.integers(2**31 - 1)))
    n = int(round(duration_s * sensor.rate_hz))
    norm = out.streams["force_norm"].data[:n]
    signals = {"force_norm": Signal(norm, sensor.rate_hz, "N"),
               "pressure": Signal(np.asarray(pressure.force_n, float), sensor.rate_hz, "N")}
    return Recording(signals=signals, surface=surface.name, category=surface.category, tool="optoforce(sim)",
                     speed_mps=float(np.pi * radius_m / duration_s), force_n=press_n, seed=int(seed),
                     source="kerzel-sim", contact=out.contact,
                     extra={"material": surface.name, "signal_model": SIGNAL_MODEL_VERSION,
                            "compliance": surface.compliance, "texture": surface.texture,
                            "compliance_n_per_s": pressure.compliance_n_per_s,
                            "time_to_threshold_s": pressure.time_to_threshold_s})
