"""Kerzel's haptic exploratory procedures (HEPs) with force feedback (seed 000, Sec. IV-C).

- **Pressure HEP** (Sec. IV-C-1): from above the sample, move down slowly at a constant speed;
  record the first contact; continue until the force threshold (~0.625 N); compliance is the
  force difference over the time difference, threshold / (t_threshold - t_contact) [N/s]
  (a stiffness *rate*: higher = stiffer; kept as the paper defines it).
- **Lateral-motion HEP** (Sec. IV-C-2): lower the sensor until the same threshold (the hybrid
  procedure: the contact force is controlled before sliding), then a wide semi-circular motion
  over the sample; the 3-axis force is sampled at 100 Hz for 3 s (300 samples) and reduced to
  its Euclidean norm ("force_norm").
- **No-feedback variant** (Fig. 3 top): the lateral motion at a fixed, once-taught height. The
  sample's local height at the initial contact point (asperities, the styrofoam base) then
  changes the contact force from one exploration to the next, so the recordings scatter.

Two back ends, one signal model (`robots.sim.sensors`, the OptoForce-like 3-axis sensor):

- the **arm**: any `robots.interface.Robot` (the PyBullet `SimUR5`, or the real UR5):
  the pressure HEP steps the TCP down at the sensor rate (one position step and one force
  reading per 10 ms tick) and stops at the threshold; the lateral HEP is `Robot.swipe` with
  `force_n=threshold` (press until the threshold, then slide) or `force_n=None` at a fixed height.
  The UR5's force-held swipe is a straight line, so on the arm the semicircle becomes a line of
  the same arc length and timing: the signal model only uses the path length, and the force
  norm is what removes the direction (Sec. IV-C-2), so the two give the same kind of signal.
- the **bulk path** (`generate`): the same procedures computed directly (descent through the
  series stiffness of dome and sample, semicircle kinematics, take-to-take perturbations)
  for the hundreds of explorations the experiments need (the arm runs ~real time: 32 x 100
  explorations would take hours). `tests/kerzel` checks that the two agree.

Recordings: the pressure HEP gives modality "pressure" (force trace [N], 100 Hz) with
`extra["compliance_n_per_s"]`; the lateral HEP gives "force_norm" [N] (300 samples at 100 Hz);
one full exploration (`explore_bulk`) carries both, as the network's input.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

import numpy as np
from tqdm import tqdm

from perception.recording import Recording, Signal
from reasoning.errors import ConfigError
from robots.interface import Robot
from robots.planning import trapezoid_profile
from robots.sim.sensors import (SIGNAL_MODEL_VERSION, OptoForceConfig, SensorStreams, effective_stiffness_n_per_m,
                                optoforce_lateral, pressure_procedure)
from robots.sim.surfaces import Surface, get_surface, kerzel_catalog

__all__ = [
    "PROCEDURES",
    "ExploreConfig",
    "compliance_from_trace",
    "pressure_bulk",
    "lateral_kinematics",
    "lateral_bulk",
    "explore_bulk",
    "combine",
    "generate",
    "prepare_sim_sample",
    "pressure_arm",
    "lateral_arm",
    "lateral_streams",
    "kerzel_surfaces",
]

PROCEDURES = ("pressure", "lateral", "both")
TOOL_NAME = "optoforce-3axis(sim)"


@dataclass(frozen=True)
class ExploreConfig:
    """Settings of both HEPs. Paper values marked (seed 000); the rest are our readings.

    threshold_n: force threshold of both HEPs [N] (Sec. IV-C-1: ~0.625 N).
    press_speed_mps: constant descent speed of the pressure HEP [m/s] ("slowly"; 2 mm/s: the
        threshold is reached within 3-60 samples at 100 Hz over the catalog's stiffnesses).
    gap_m: start height above the sample [m]. rate_hz: sensor rate (Sec. IV-C-2: 100 Hz).
    lower_speed_mps: descent speed of the lateral HEP's lowering [m/s]: slow enough that the
        100 Hz feedback stops within a few % of the threshold (k * v / rate <= 4 %).
    lateral_samples: 300 (3 s at 100 Hz, Sec. IV-C-2). radius_m: the semicircle's radius [m]
        (a "wide" semicircle inside the 10 cm sample of Sec. IV-D). lateral_accel_mps2: ramp [m/s^2].
    start_sigma_m: where on the sample an exploration starts (motor inaccuracy) [m].
    height_sigma_m: the sample's local height at the initial contact point [m] ("slight
        asperities", Sec. IV-C-2; 0.1 mm: a 4 cm styrofoam base and a hand-cut sample).
    relief_sigma_m: height change of the sample along the path [m] (a slight tilt).
    timeline_rate_hz: rate of the signal model's internal timeline [Hz]. The OptoForce at 100 Hz
        needs no 44.1 kHz audio timeline; 11025 Hz is 4x faster and agrees with it to < 1 mN
        (tests/kerzel); 44100 calls `optoforce_lateral` itself.
    """

    threshold_n: float = 0.625
    press_speed_mps: float = 2e-3
    gap_m: float = 1e-3
    rate_hz: float = 100.0
    lower_speed_mps: float = 5e-4
    lateral_samples: int = 300
    radius_m: float = 0.04
    lateral_accel_mps2: float = 0.5
    start_sigma_m: float = 2e-3
    height_sigma_m: float = 1e-4
    relief_sigma_m: float = 1e-5
    timeline_rate_hz: float = 11025.0
    sensor: OptoForceConfig = field(default_factory=OptoForceConfig)

    def __post_init__(self) -> None:
        for name in ("threshold_n", "press_speed_mps", "gap_m", "rate_hz", "lower_speed_mps", "radius_m",
                     "lateral_accel_mps2", "timeline_rate_hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"ExploreConfig.{name} = {v!r}; expected a positive finite value")
        for name in ("start_sigma_m", "height_sigma_m", "relief_sigma_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"ExploreConfig.{name} = {v!r}; expected a finite value >= 0")
        if int(self.lateral_samples) < 10:
            raise ConfigError(f"ExploreConfig.lateral_samples = {self.lateral_samples}; expected >= 10")
        if self.threshold_n >= self.sensor.normal_capacity_n:
            raise ConfigError(f"threshold {self.threshold_n} N is not below the sensor's capacity "
                              f"{self.sensor.normal_capacity_n} N")

    @property
    def duration_s(self) -> float:
        """Length of the lateral recording [s] (300 samples at 100 Hz: 3 s)."""
        return self.lateral_samples / self.rate_hz

    @property
    def arc_length_m(self) -> float:
        """Path length of the semicircle [m]."""
        return float(np.pi * self.radius_m)

    @property
    def slide_speed_mps(self) -> float:
        """Cruise speed [m/s] that covers the arc in the recording time with the trapezoid ramps
        (L / v + v / a = duration: the motion just fills the 3 s)."""
        L, a, T = self.arc_length_m, self.lateral_accel_mps2, self.duration_s
        disc = (a * T) ** 2 - 4 * a * L
        if disc < 0:
            raise ConfigError(f"arc of {L:.3f} m cannot be covered in {T} s at {a} m/s^2; expected a smaller "
                              "radius_m or a larger lateral_accel_mps2")
        return float((a * T - np.sqrt(disc)) / 2)

    def dome_stiffness(self, surface: Surface) -> float:
        """Series stiffness of the OptoForce dome and the sample [N/m]."""
        return effective_stiffness_n_per_m(surface.stiffness_n_per_m, self.sensor.dome_stiffness_n_per_m)


def kerzel_surfaces(names: Sequence[str] | None = None) -> list[Surface]:
    """Kerzel's Table I materials (all 32 in ID order, or the given names / ID numbers)."""
    cat = kerzel_catalog()
    if not names:
        return list(cat.values())
    out = []
    for n in names:
        key = str(n)
        if key.isdigit():
            key = next((k for k in cat if k.startswith(f"kerzel{int(key):02d}_")), key)
        out.append(get_surface(key) if key not in cat else cat[key])
    return out


def _quantise(x, sensor: OptoForceConfig, cap: float):
    return np.clip(np.round(np.asarray(x) / sensor.resolution_n) * sensor.resolution_n, -cap, cap)


# ============================================================================ pressure HEP
def compliance_from_trace(t_s, force_n, threshold_n: float = 0.625, contact_level_n: float = 0.01
                          ) -> tuple[float, float, float]:
    """(t_contact [s], t_threshold [s], compliance [N/s]) of a pressure-HEP force trace.

    Contact: the first sample over `contact_level_n` (4 x the 2.5 mN resolution: above the
    noise); threshold: the first at or over `threshold_n`; compliance = threshold / (difference),
    at least one sample period (Sec. IV-C-1, as `robots.sim.sensors.pressure_procedure`).
    """
    t = np.asarray(t_s, dtype=float)
    f = np.asarray(force_n, dtype=float)
    over_c = np.flatnonzero(f > contact_level_n)
    over_t = np.flatnonzero(f >= threshold_n)
    if len(over_c) == 0 or len(over_t) == 0:
        raise ConfigError(f"pressure trace (max {f.max() if f.size else float('nan'):.3f} N) never reached the "
                          f"contact level {contact_level_n} N and the threshold {threshold_n} N")
    tc, tt = float(t[over_c[0]]), float(t[over_t[0]])
    dt = max(tt - tc, float(np.median(np.diff(t))) if len(t) > 1 else 1e-2)
    return tc, tt, threshold_n / dt


def _pressure_recording(surface: Surface, t_s, force_n, cfg: ExploreConfig, *, seed: int, source: str,
                        extra: dict | None = None) -> Recording:
    tc, tt, comp = compliance_from_trace(t_s, force_n, cfg.threshold_n, 4 * cfg.sensor.resolution_n)
    info = {"material": surface.name, "signal_model": SIGNAL_MODEL_VERSION, "procedure": "pressure",
            "compliance_n_per_s": comp,
            "t_contact_s": tc, "t_threshold_s": tt, "compliance_rating": surface.compliance,
            "texture_rating": surface.texture, "threshold_n": cfg.threshold_n}
    info.update(extra or {})
    return Recording(signals={"pressure": Signal(np.asarray(force_n, dtype=float), cfg.rate_hz, "N")},
                     surface=surface.name, category=surface.category, tool=TOOL_NAME,
                     speed_mps=cfg.press_speed_mps, force_n=cfg.threshold_n, seed=int(seed), source=source,
                     contact=True, extra=info)


def pressure_bulk(surface: Surface | str, seed: int, config: ExploreConfig | None = None) -> Recording:
    """One pressure HEP over `surface` without the arm (`robots.sim.sensors.pressure_procedure`).

    The start height varies with the sample's local height (`height_sigma_m`), so the moment of
    contact falls anywhere inside a sample period, as on the real arm.
    """
    cfg = config or ExploreConfig()
    surface = get_surface(surface) if isinstance(surface, str) else surface
    rng = np.random.default_rng([int(seed), 7])
    gap = max(cfg.gap_m + rng.normal(0.0, cfg.height_sigma_m), 0.2 * cfg.gap_m)
    reach_m = gap + 2 * cfg.threshold_n / cfg.dome_stiffness(surface)  # twice the depth: ample time
    res = pressure_procedure(surface, sensor=cfg.sensor, press_speed_mps=cfg.press_speed_mps,
                             threshold_n=cfg.threshold_n, gap_m=gap, max_time_s=reach_m / cfg.press_speed_mps + 0.5,
                             seed=int(rng.integers(0, 2**31 - 1)))
    return _pressure_recording(surface, res.t_s, res.force_n, cfg, seed=seed, source="bulk",
                               extra={"gap_m": gap})


# ============================================================================ lateral HEP
@dataclass
class LateralKinematics:
    """Time stamps [s] from the slide start, contact-point path (N, 3) [m], normal force [N] (N,),
    and the force reached before sliding [N]."""

    t_s: np.ndarray
    positions_m: np.ndarray
    normal_force_n: np.ndarray
    pre_slide_force_n: float


def lateral_kinematics(surface: Surface, rng: np.random.Generator, config: ExploreConfig | None = None,
                       feedback: bool = True, knot_rate_hz: float = 1000.0) -> LateralKinematics:
    """The bulk lateral HEP's motion and contact force (see the module doc).

    With feedback the sensor is lowered at `lower_speed_mps` and stops at the first 100 Hz
    reading at or over the threshold (overshoot <= k v / rate); without, it slides at the height
    taught for a nominal sample, and the local height error h0 ~ N(0, height_sigma_m) changes the
    force by k h0. During the slide the height is held and the sample's slight tilt changes the
    force by k * tilt * s.
    """
    cfg = config or ExploreConfig()
    k = cfg.dome_stiffness(surface)
    thr = cfg.threshold_n
    h0 = float(rng.normal(0.0, cfg.height_sigma_m))
    if feedback:
        step_n = k * cfg.lower_speed_mps / cfg.rate_hz
        pre = thr + float(rng.uniform(0.0, 1.0)) * step_n
    else:
        pre = max(thr + k * h0, 0.0)
    L = cfg.arc_length_m
    prof = trapezoid_profile(L, cfg.slide_speed_mps, cfg.lateral_accel_mps2, 1.0 / knot_rate_hz)
    t = np.arange(int(np.ceil((cfg.duration_s + 0.02) * knot_rate_hz)) + 1) / knot_rate_hz
    s, _, _ = prof.at(t)
    s = np.clip(s, 0.0, L)
    centre = rng.normal(0.0, cfg.start_sigma_m, 2)
    heading = float(rng.uniform(-np.pi, np.pi))  # where the semicircle starts on the sample
    theta = heading + s / cfg.radius_m
    pos = np.stack([centre[0] + cfg.radius_m * np.cos(theta), centre[1] + cfg.radius_m * np.sin(theta),
                    np.zeros_like(s)], axis=1)
    tilt = float(rng.normal(0.0, cfg.relief_sigma_m)) / L
    force = np.maximum(pre + k * tilt * s, 0.0) if pre > 0 else np.zeros_like(s)
    return LateralKinematics(t, pos, force, float(pre))


def lateral_streams(surface: Surface, t_s, positions_m, normal_force_n, *, seed: int,
                    config: ExploreConfig | None = None) -> SensorStreams:
    """The OptoForce's 3-axis reading and its norm for a lateral motion (signal model of
    `robots.sim.sensors.optoforce_lateral`, on a `timeline_rate_hz` internal timeline)."""
    cfg = config or ExploreConfig()
    return optoforce_lateral(surface, t_s, positions_m, normal_force_n, sensor=cfg.sensor, seed=seed,
                             timeline_rate_hz=cfg.timeline_rate_hz)


def _lateral_recording(surface: Surface, t_s, positions_m, normal_force_n, cfg: ExploreConfig, *, seed: int,
                       source: str, feedback: bool, pre_slide_n: float, extra: dict | None = None) -> Recording:
    out = lateral_streams(surface, t_s, positions_m, normal_force_n, seed=seed, config=cfg)
    n = int(cfg.lateral_samples)
    norm = np.asarray(out.streams["force_norm"].data, dtype=float)
    if len(norm) < n:
        raise ConfigError(f"lateral motion gave {len(norm)} samples; expected {n} ({cfg.duration_s} s at "
                          f"{cfg.rate_hz} Hz): the motion log is too short")
    info = {"material": surface.name, "signal_model": SIGNAL_MODEL_VERSION, "procedure": "lateral",
            "feedback": bool(feedback),
            "pre_slide_force_n": float(pre_slide_n), "compliance_rating": surface.compliance,
            "texture_rating": surface.texture, "threshold_n": cfg.threshold_n}
    info.update(extra or {})
    return Recording(signals={"force_norm": Signal(norm[:n], cfg.rate_hz, "N")}, surface=surface.name,
                     category=surface.category, tool=TOOL_NAME, speed_mps=cfg.slide_speed_mps,
                     force_n=float(pre_slide_n), seed=int(seed), source=source, contact=bool(out.contact),
                     extra=info)


def lateral_bulk(surface: Surface | str, seed: int, config: ExploreConfig | None = None,
                 feedback: bool = True) -> Recording:
    """One lateral-motion HEP over `surface` without the arm ("force_norm", 300 samples)."""
    cfg = config or ExploreConfig()
    surface = get_surface(surface) if isinstance(surface, str) else surface
    rng = np.random.default_rng([int(seed), 11])
    kin = lateral_kinematics(surface, rng, cfg, feedback)
    return _lateral_recording(surface, kin.t_s, kin.positions_m, kin.normal_force_n, cfg,
                              seed=int(rng.integers(0, 2**31 - 1)), source="bulk", feedback=feedback,
                              pre_slide_n=kin.pre_slide_force_n, extra={"take_seed": int(seed)})


def explore_bulk(surface: Surface | str, seed: int, config: ExploreConfig | None = None,
                 feedback: bool = True) -> Recording:
    """One full exploration (pressure then lateral HEP): "pressure" and "force_norm" together."""
    cfg = config or ExploreConfig()
    surface = get_surface(surface) if isinstance(surface, str) else surface
    return combine(pressure_bulk(surface, seed, cfg), lateral_bulk(surface, seed, cfg, feedback))


def combine(pressure: Recording, lateral: Recording) -> Recording:
    """One full exploration from a pressure HEP and a lateral HEP recording of the same sample:
    both signals, the lateral one's metadata plus the pressure one's (compliance, contact times)."""
    extra = {**lateral.extra, **{k: v for k, v in pressure.extra.items() if k != "procedure"}, "procedure": "both"}
    return replace(lateral, signals={**pressure.signals, **lateral.signals}, extra=extra)


def generate(surfaces: Iterable[Surface | str], repeats: int, seed: int, *, procedure: str = "both",
             feedback: bool = True, config: ExploreConfig | None = None, progress: bool = True,
             jobs: int = 1) -> list[Recording]:
    """`repeats` bulk explorations of every surface, deterministic given `seed`.

    Exploration i of surface j uses the seed sequence [seed, j, i] (an exploration does not
    change when others are added). procedure: "pressure", "lateral" or "both". `jobs` > 1
    computes them in that many forked worker processes; the recordings do not depend on it.
    """
    if procedure not in PROCEDURES:
        raise ConfigError(f"procedure {procedure!r}; expected one of {list(PROCEDURES)}")
    if repeats < 1:
        raise ConfigError(f"repeats={repeats}; expected at least 1 exploration per material")
    cfg = config or ExploreConfig()
    surfaces = [get_surface(s) if isinstance(s, str) else s for s in surfaces]
    work = [(procedure, feedback, cfg, int(seed), j, s, i) for j, s in enumerate(surfaces) for i in range(repeats)]
    bar = dict(total=len(work), desc=f"{procedure} HEPs", unit="exploration", disable=not progress, leave=False)
    if jobs > 1 and len(work) > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(int(jobs)) as pool:
            return list(tqdm(pool.imap(_explore_one, work, chunksize=16), **bar))
    return [_explore_one(w) for w in tqdm(work, **bar)]


def _explore_one(work: tuple) -> Recording:
    """Exploration i of surface j (one `generate` work item)."""
    procedure, feedback, cfg, seed, j, surface, i = work
    take = int(np.random.default_rng([seed, j, i]).integers(0, 2**31 - 1))
    if procedure == "pressure":
        rec = pressure_bulk(surface, take, cfg)
    elif procedure == "lateral":
        rec = lateral_bulk(surface, take, cfg, feedback)
    else:
        rec = explore_bulk(surface, take, cfg, feedback)
    rec.extra.update({"take": i, "explore_seed": seed})
    return rec


# ============================================================================ the arm
def prepare_sim_sample(world, surface: Surface, config: ExploreConfig | None = None) -> None:
    """Put `surface` on the simulated patch: PyBullet contact stiffness = dome in series with the
    sample (the arm then feels what the OptoForce dome feels), friction = the sample's."""
    cfg = config or ExploreConfig()
    world.set_surface(surface.mu_kinetic, surface.restitution, which="patch", stiffness_npm=cfg.dome_stiffness(surface),
                      pad_mu_ratio=surface.pad_mu_ratio)


def _reading(robot: Robot, normal: np.ndarray, rng: np.random.Generator, sensor: OptoForceConfig) -> float:
    f = float(robot.tcp_wrench()[:3] @ normal) + float(rng.normal(0.0, sensor.noise_n))
    return float(_quantise(f, sensor, sensor.normal_capacity_n))


def pressure_arm(robot: Robot, surface: Surface, T_above: np.ndarray, seed: int,
                 config: ExploreConfig | None = None, max_samples: int = 400) -> Recording:
    """The pressure HEP on an arm: from `T_above` (the TCP `gap_m` over the sample, tool z down)
    step down `press_speed_mps / rate_hz` per sensor tick, read the force after each step, stop
    at the threshold, lift back to `T_above`. Raises if the threshold is not reached.
    """
    cfg = config or ExploreConfig()
    rng = np.random.default_rng([int(seed), 3])
    T_above = np.asarray(T_above, dtype=float)
    down = T_above[:3, 2].copy()
    robot.move_linear(T_above, speed_mps=0.05, accel_mps2=0.5)
    step_m = cfg.press_speed_mps / cfg.rate_hz
    forces = []
    try:
        for k in range(1, max_samples + 1):
            T = T_above.copy()
            T[:3, 3] += down * step_m * k
            robot.move_linear(T, speed_mps=cfg.press_speed_mps * 5, accel_mps2=0.5)
            forces.append(_reading(robot, -down, rng, cfg.sensor))
            if forces[-1] >= cfg.threshold_n:
                break
        else:
            raise ConfigError(f"pressure HEP on {surface.name!r}: {max_samples * step_m * 1e3:.1f} mm down without "
                              f"reaching {cfg.threshold_n} N (max {max(forces):.3f} N); expected the sample "
                              "under the tool")
    finally:
        robot.move_linear(T_above, speed_mps=0.05, accel_mps2=0.5)
    t = np.arange(1, len(forces) + 1) / cfg.rate_hz
    return _pressure_recording(surface, t, forces, cfg, seed=seed, source="sim-ur5", extra={"step_m": step_m})


def lateral_arm(robot: Robot, surface: Surface, T_start: np.ndarray, seed: int, config: ExploreConfig | None = None,
                feedback: bool = True, direction=(1.0, 0.0, 0.0), surface_z_m: float | None = None) -> Recording:
    """The lateral HEP on an arm via `Robot.swipe` (a line of the semicircle's length and timing).

    feedback: `T_start` is above the sample; the swipe presses until the threshold, then slides
    holding it. No feedback: the slide runs at the fixed height taught for a nominal sample
    (`surface_z_m` minus the threshold's depth) plus the local height error h0 ~ N(0,
    height_sigma_m), with no force control.
    """
    cfg = config or ExploreConfig()
    rng = np.random.default_rng([int(seed), 5])
    T0 = np.asarray(T_start, dtype=float).copy()
    down = T0[:3, 2].copy()
    v = cfg.slide_speed_mps
    if feedback:
        log = robot.swipe(T0, direction, cfg.arc_length_m, v, cfg.lateral_accel_mps2, force_n=cfg.threshold_n)
        pre = log.extra.get("contact_force_n")
    else:
        if surface_z_m is None:
            raise ConfigError("lateral_arm without feedback needs surface_z_m (the taught sample height) [m]")
        depth = cfg.threshold_n / cfg.dome_stiffness(surface) - float(rng.normal(0.0, cfg.height_sigma_m))
        T0[:3, 3] += down * (T0[2, 3] - surface_z_m) / max(-down[2], 1e-9)  # onto the surface plane
        T0[:3, 3] += down * depth
        log = robot.swipe(T0, direction, cfg.arc_length_m, v, cfg.lateral_accel_mps2, force_n=None)
        pre = None
    t = np.asarray(log.t_s, dtype=float)
    fn = np.maximum(np.asarray(log.normal_force_n, dtype=float), 0.0)
    pos = np.asarray(log.positions_m, dtype=float)
    if pre is None:
        pre = float(fn[0]) if len(fn) else 0.0
    # The swipe log ends when the line does: the arm then rests in place for the rest of the 3 s.
    t_end = cfg.duration_s + 0.02
    if t[-1] < t_end:
        extra_t = np.arange(t[-1] + 1e-3, t_end + 1e-3, 1e-3)
        t = np.concatenate([t, extra_t])
        pos = np.concatenate([pos, np.repeat(pos[-1:], len(extra_t), axis=0)])
        fn = np.concatenate([fn, np.full(len(extra_t), fn[-1])])
    return _lateral_recording(surface, t - t[0], pos, fn, cfg, seed=int(rng.integers(0, 2**31 - 1)), source="sim-ur5",
                              feedback=feedback, pre_slide_n=float(pre),
                              extra={"log_samples": len(log),
                                     "log_normal_force_n_mean": float(np.mean(log.normal_force_n))})
