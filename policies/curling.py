"""Executing a curling shot in the simulated cell (issue 8; seed 001, Sec. V-B, Fig. 9).

One shot = put block a at the grasp point (and b at the house's front edge for a raise or a
takeout), deliver a at the planned release (x_r, v_r), let the blocks slide on the lane with the
surface's TRUE friction, and read where they stop from the simulator state (`ShotOutcome`: the
simulation's truth, for reports and for rollouts on a believed friction). With `measure=True`
the shot also says what a real cell would know of it (`ShotObservation`): the release as the
robot knows it and the stops as the overhead lane camera measures them
(`policies.outcome.measure_stops`). Decisions that learn from a shot read only that.

Two delivery modes, and every outcome says which one ran:

- "arm": the SimUR5 grasps a, follows an IK-planned straight line (`robots.planning.plan_line`:
  trapezoidal profile, joint position/speed limits checked before anything moves) and opens the
  gripper at t_r (`Robot.timed_release`). A planner `SafetyError` (e.g. the elbow's 180 deg/s)
  becomes an `InfeasibleShotError` naming that limit.
- "block": a is given the planned release state directly in the World (position x_r, velocity
  v_r), the "if the arm is not ready" fallback of the brief, and the fast mode the refinement
  rollouts use.

Noise model (`NoiseModel`, all seeded by the trial's rng, off with `NoiseModel.off()`):
release-timing jitter (the gripper opens `N(0, jitter)` s late/early: in the cruise that moves
x_r by v dt), gripper velocity error (relative, `N(0, s_v)` on v_r), block placement error (a in
the gripper and b on the lane, along and across the line), and friction varying along the lane
(mu(x) = mu_true (1 + delta(x)), delta a smooth random field of relative standard deviation
`friction_rel_sigma` and correlation length ~`friction_corr_m`, applied per block as it slides).

Analytic-vs-simulator gap: `refine_release` re-aims v_r with a few noiseless rollouts of the
blocks alone in a sandbox World on the BELIEVED friction (never the true one): a secant search on
the simulated stop. `analytic` plans go straight from the physics; `refined` ones come from it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from reasoning.errors import ConfigError, InfeasibleShotError
from reasoning.shots import ArmLimits, ReleasePlan, Sheet, plan_for_speed, success
from robots.sim.world import World, WorldConfig

__all__ = [
    "FrictionField",
    "NoiseModel",
    "ShotObservation",
    "ShotOutcome",
    "SlideStep",
    "arm_limits_for",
    "arm_world_config",
    "execute_shot",
    "refine_release",
    "sheet_for_world",
    "simulate_release",
    "surface_aware_slides",
]

MODES = ("arm", "block")
#: Simulated time between video frames [s] (25 frames per second of simulated time).
FRAME_PERIOD_S = 0.04
#: Height of the jaw centre above the held block's centre [m] (see `_deliver_with_arm`).
GRASP_ABOVE_CENTER_M = 0.012


@dataclass(frozen=True)
class NoiseModel:
    """Execution noise of one shot (standard deviations; see the module docstring).

    release_jitter_s [s]: gripper opening time error (UR gripper I/O latency is a few ms).
    speed_rel_sigma [-]: relative error of the release speed (arm tracking).
    grasp_sigma_m [m]: where a sits in the gripper, along and across the line.
    placement_sigma_m [m]: where b is put at the house edge, along and across the line.
    friction_rel_sigma [-]: relative variation of mu along the lane; friction_corr_m [m] its
        correlation length.
    """

    release_jitter_s: float = 0.002
    speed_rel_sigma: float = 0.005
    grasp_sigma_m: float = 0.001
    placement_sigma_m: float = 0.002
    friction_rel_sigma: float = 0.02
    friction_corr_m: float = 0.05

    @classmethod
    def off(cls) -> "NoiseModel":
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.05)

    @property
    def enabled(self) -> bool:
        return any(v > 0 for v in (self.release_jitter_s, self.speed_rel_sigma,
                                   self.grasp_sigma_m, self.placement_sigma_m,
                                   self.friction_rel_sigma))

    def outcome_sigma_m(self, slide_m: float = 0.2) -> float:
        """Rough standard deviation [m] of a stop this noise causes over a `slide_m` slide,
        for the decision's P(success): speed error doubles in distance, friction variation
        averages over ~slide/corr patches, placement and timing add directly."""
        n_patch = max(slide_m / max(self.friction_corr_m, 1e-3), 1.0)
        return math.sqrt((2 * self.speed_rel_sigma * slide_m) ** 2
                         + (self.friction_rel_sigma * slide_m) ** 2 / n_patch
                         + self.grasp_sigma_m ** 2 + self.placement_sigma_m ** 2
                         + (self.release_jitter_s * 1.0) ** 2)


class FrictionField:
    """delta(x): a smooth zero-mean random field along the lane, relative friction variation.

    Sum of 8 random-phase cosines with wavelengths around 4x the correlation length, scaled to
    the requested standard deviation; deterministic for a given rng draw.
    """

    def __init__(self, rel_sigma: float, corr_m: float, rng: np.random.Generator):
        self.rel_sigma = float(rel_sigma)
        n = 8
        self.k = 2 * np.pi / (corr_m * rng.uniform(2.0, 6.0, n))
        self.phase = rng.uniform(0, 2 * np.pi, n)
        self.amp = np.sqrt(2.0 / n) * self.rel_sigma     # var(sum) = n amp^2 / 2 = sigma^2

    def __call__(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, dtype=float)[..., None]
        d = np.sum(self.amp * np.cos(self.k * x + self.phase), axis=-1)
        return np.clip(d, -0.5, 0.5)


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


@dataclass
class ShotOutcome:
    """What one executed shot did, read from the simulator (lane coordinates s = world x [m]).

    Simulation truth: for reports, for the analytic-vs-simulator checks and for rollouts on a
    BELIEVED friction (`refine_release`). A decision about the real lane reads `observation`.

    mode: "arm" or "block" (how a was delivered). plan: the release that was commanded.
    release_x_m / release_v_mps: a's state at the release in the simulator (after noise): the
        TCP x and the block body's velocity just after opening (arm), the noisy state given to
        the block (block).
    stop_a_m / stop_b_m: where the blocks stopped (NaN b for a slide); lateral_*: their y [m].
    error_m: slide: stop_a - target; raise: stop_b - tee; takeout: stop_b - house exit.
    success: by `reasoning.shots.success`. mu_true: the lane's friction.
    track: (t [s], x_a, y_a, x_b, y_b) samples for plots.
    observation: what the cell measured (`execute_shot(..., measure=True)`), else None.
    """

    shot: str
    mode: str
    plan: ReleasePlan
    release_x_m: float
    release_v_mps: float
    stop_a_m: float
    stop_b_m: float
    lateral_a_m: float
    lateral_b_m: float
    error_m: float
    success: bool
    mu_true: float
    track: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 5)))
    observation: ShotObservation | None = None

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("track")
        d["plan"] = self.plan.as_dict()
        return d


# ------------------------------------------------------------------------------ geometry
def sheet_for_world(config: WorldConfig | None = None, **overrides) -> Sheet:
    """The `Sheet` on the world's lane: s = world x; lane ends from the lane box."""
    cfg = config or WorldConfig()
    lx, _ = cfg.lane_center_xy_m
    half = cfg.lane_size_m[0] / 2
    kw = dict(lane_start_m=lx - half, lane_end_m=lx + half, block_size_m=cfg.block_size_m)
    kw.update(overrides)
    return Sheet(**kw)


def arm_limits_for(robot_limits=None, **overrides) -> ArmLimits:
    """Release limits: the reasoning defaults (measured along the sim lane), capped by the
    robot's own Cartesian speed/acceleration limits when they are stricter."""
    base = ArmLimits()
    if robot_limits is not None:
        base = replace(base, max_speed_mps=min(base.max_speed_mps, robot_limits.tcp_speed_max_mps),
                       max_accel_mps2=min(base.max_accel_mps2, robot_limits.tcp_accel_max_mps2))
        base = replace(base, accel_mps2=min(base.accel_mps2, base.max_accel_mps2))
    return replace(base, **overrides)


def _lane_y(config: WorldConfig) -> float:
    return float(config.lane_center_xy_m[1])


def _target_of(shot: str, sheet: Sheet, plan: ReleasePlan) -> float:
    return plan.target_m if shot == "slide" else (sheet.tee_m if shot == "raise" else sheet.house_exit_m)


# ------------------------------------------------------------------------------ stepping
def _slide_until_rest(world: World, bodies: list[int], field_: FrictionField | None,
                      max_time_s: float = 6.0, every: int = 5, track: list | None = None,
                      t0: float = 0.0, speed_tol_mps: float = 2e-4) -> None:
    """Step the world until every body is at rest, updating the friction field per block."""
    dt = world.config.time_step_s
    for i in range(int(max_time_s / (dt * every))):
        states = [world.body_state(b) for b in bodies]
        if field_ is not None:
            for b, s in zip(bodies, states):
                world.set_block_friction_scale(b, 1.0 + float(field_(s.position_m[0])))
        if track is not None:
            row = [t0 + i * every * dt]
            for s in states:
                row += [s.position_m[0], s.position_m[1]]
            track.append(row + [np.nan] * (5 - len(row)))
        if i > 2 and all(s.speed_mps < speed_tol_mps and abs(s.velocity_mps[2]) < speed_tol_mps
                         for s in states):
            return
        world.step(every)


# ------------------------------------------------------------------------------ block mode
def simulate_release(x_r_m: float, v_r_mps: float, mu: float, sheet: Sheet, shot: str,
                     alpha: float = 0.7, m_a_kg: float = 0.1, m_b_kg: float = 0.1,
                     lateral_a_m: float = 0.0, b_offset_m: tuple[float, float] = (0.0, 0.0),
                     field_: FrictionField | None = None, seed: int = 0,
                     world_config: WorldConfig | None = None, record: bool = False,
                     observe=None, on_frame=None) -> tuple[float, float, float, float, np.ndarray]:
    """Blocks alone in a fresh World (no arm): a placed at x_r moving at v_r along the lane.

    `observe(world, None)`, if given, is called once the blocks rest (e.g. to measure them by
    camera). Returns (stop_a, stop_b, y_a, y_b, track) [m]; stop_b/y_b NaN for a slide.
    """
    cfg = replace(world_config or WorldConfig(), load_robot=False)
    y0 = _lane_y(cfg)
    with World(seed, cfg) as world:
        if on_frame is not None:
            world.add_step_listener(on_frame, FRAME_PERIOD_S)
        world.set_surface(mu, alpha)
        a = world.add_block((x_r_m, y0 + lateral_a_m), mass_kg=m_a_kg, size_m=sheet.block_size_m,
                            rgba=(0.1, 0.3, 0.9, 1))
        bodies = [a]
        if shot != "slide":
            bodies.append(world.add_block((sheet.b_start_m + b_offset_m[0], y0 + b_offset_m[1]),
                                          mass_kg=m_b_kg, size_m=sheet.block_size_m))
        world.step(20)                                  # settle onto the lane
        world.set_block_velocity(a, (v_r_mps, 0.0, 0.0))
        track: list | None = [] if record else None
        _slide_until_rest(world, bodies, field_, track=track)
        states = world.block_states()
        if observe is not None:
            observe(world, None)
    sa, ya = float(states[0].position_m[0]), float(states[0].position_m[1]) - y0
    if shot == "slide":
        sb = yb = float("nan")
    else:
        sb, yb = float(states[1].position_m[0]), float(states[1].position_m[1]) - y0
    return sa, sb, ya, yb, np.asarray(track if record else np.zeros((0, 5)), dtype=float)


def refine_release(plan: ReleasePlan, sheet: Sheet, limits: ArmLimits, alpha: float = 0.7,
                   m_a_kg: float = 0.1, m_b_kg: float = 0.1, mu: float | None = None,
                   rounds: int = 2, probes: int = 5, probe_mps: float = 0.005,
                   tol_m: float = 3e-4,
                   mode: str = "block",
                   world_config: WorldConfig | None = None) -> tuple[ReleasePlan, list[dict]]:
    """Close the analytic-vs-simulator gap: re-aim v_r so that a noiseless rollout on the
    BELIEVED friction `mu` (default `plan.mu`) stops where the analytic model said the plan
    would (a's stop for a slide, b's otherwise). At most `rounds` rounds of `probes` rollouts, in `mode` ("block": the blocks alone; "arm": the whole delivery, so the arm's tracking and
    release are corrected too). Returns the re-aimed plan (limits re-checked: an infeasible
    refinement raises `InfeasibleShotError`) and the rollouts [{v_r_mps, error_m}].
    """
    mu = plan.mu if mu is None else float(mu)
    shot = plan.shot
    aim = plan.stop_a_m if shot == "slide" else plan.stop_b_m
    history: list[dict] = []

    def at(v: float, check: bool = False) -> ReleasePlan:
        return plan_for_speed(shot, v, mu, limits, sheet, plan.target_m, m_a_kg, m_b_kg, alpha,
                              check=check)

    def rollout(v: float) -> float:
        out = execute_shot(at(v), mu, sheet, alpha=alpha, m_a_kg=m_a_kg, m_b_kg=m_b_kg,
                           noise=NoiseModel.off(), mode=mode, world_config=world_config,
                           limits=limits)
        err = (out.stop_a_m if shot == "slide" else out.stop_b_m) - aim
        history.append({"v_r_mps": float(v), "error_m": float(err)})
        return err

    def analytic(v: float) -> float:
        p = at(v)
        return p.stop_a_m if shot == "slide" else p.stop_b_m

    # The simulated outcome is not smooth in v_r: a two-block impact resolved on 1 ms steps
    # scatters b's stop by several mm (with rare ~25 mm outliers) for a 0.005 m/s change, and
    # the arm releases on a sample. So rather than a secant on single rollouts, each round takes
    # the MEDIAN residual of `probes` rollouts around v (slope fixed to the analytic one) and
    # steps by offset / slope.
    v = plan.v_r_mps
    slope = (analytic(v + 1e-3) - analytic(v - 1e-3)) / 2e-3
    for _ in range(rounds):
        speeds = v + probe_mps * np.arange(-(probes // 2), probes // 2 + 1)
        errors = np.array([rollout(float(u)) for u in speeds])
        offset = float(np.median(errors - slope * (speeds - v)))
        if abs(offset) < tol_m:
            break
        v = v - offset / slope
    return at(v, check=True), history


# ------------------------------------------------------------------------------ execution
def execute_shot(plan: ReleasePlan, mu_true: float, sheet: Sheet, *, alpha: float = 0.7,
                 m_a_kg: float = 0.1, m_b_kg: float = 0.1, noise: NoiseModel = NoiseModel(),
                 seed: int = 0, mode: str = "block", world_config: WorldConfig | None = None,
                 limits: ArmLimits | None = None, record: bool = False,
                 tolerance_m: float = 0.01, observe=None, on_frame=None,
                 measure: bool = False) -> ShotOutcome:
    """Execute `plan` on a lane of true friction `mu_true` and measure the stops.

    Args:
        plan: the release (from `reasoning.shots` / `reasoning.decision`, maybe refined).
        mu_true: the surface's true kinetic friction [-] (the world's; never told the planner).
        alpha: block-pair restitution the world uses [-].
        noise: execution noise (seeded from `seed`).
        mode: "arm" (SimUR5 + IK-planned line + timed release) or "block" (release state given).
        tolerance_m: slide success window [m].
        observe: `observe(world, robot)` is called once the blocks rest (robot None in block
            mode), after the camera's look when `measure` is set.
        measure: also fill `ShotOutcome.observation`: the release as the robot knows it and the
            stops by the lane camera (`policies.outcome.measure_stops`, ~0.25 s per shot).
    """
    if mode not in MODES:
        raise ConfigError(f"mode {mode!r} is not one of {MODES}")
    rng = np.random.default_rng(seed)
    field_ = (FrictionField(noise.friction_rel_sigma, noise.friction_corr_m, rng)
              if noise.friction_rel_sigma > 0 else None)
    jitter = rng.normal(0.0, noise.release_jitter_s) if noise.release_jitter_s > 0 else 0.0
    v_err = rng.normal(0.0, noise.speed_rel_sigma) if noise.speed_rel_sigma > 0 else 0.0
    grasp = rng.normal(0.0, noise.grasp_sigma_m, 2) if noise.grasp_sigma_m > 0 else np.zeros(2)
    place = rng.normal(0.0, noise.placement_sigma_m, 2) if noise.placement_sigma_m > 0 else np.zeros(2)
    shot = plan.shot
    seen: dict = {}
    look = observe
    if measure:
        def look(world, robot) -> None:
            from policies.outcome import measure_stops

            y0 = _lane_y(world.config)
            for name, xy in measure_stops(world, robot, shot).items():
                seen[name] = (float(xy[0]), float(xy[1]) - y0)
            if observe is not None:
                observe(world, robot)
    if mode == "arm":
        out = _deliver_with_arm(plan, mu_true, sheet, alpha=alpha, m_a_kg=m_a_kg, m_b_kg=m_b_kg,
                               jitter_s=jitter, speed_scale=1.0 + v_err, grasp_offset_m=grasp,
                               b_offset_m=place, field_=field_, seed=seed,
                               world_config=world_config, limits=limits, record=record,
                               observe=look, on_frame=on_frame)
        x_rel, v_rel, sa, sb, ya, yb, track, tcp_x, tcp_v = out
        known = (tcp_x, tcp_v, "measured TCP")
    else:
        # Block mode: the release state the arm would give, with the same noise sources.
        v_rel = plan.v_r_mps * (1.0 + v_err)
        x_rel = plan.x_r_m + grasp[0] + plan.v_r_mps * jitter
        sa, sb, ya, yb, track = simulate_release(
            x_rel, v_rel, mu_true, sheet, shot, alpha, m_a_kg, m_b_kg, lateral_a_m=grasp[1],
            b_offset_m=(place[0], place[1]), field_=field_, seed=seed,
            world_config=world_config, record=record, observe=look, on_frame=on_frame)
        # No arm, so no TCP to read: the robot knows only what it commanded (see ShotObservation).
        known = (plan.x_r_m, plan.v_r_mps, "commanded (block mode: no arm to measure)")
    observation = None
    if measure:
        nan2 = (float("nan"), float("nan"))
        (ca, cya), (cb, cyb) = seen["a"], seen.get("b", nan2)
        observation = ShotObservation(release_x_m=float(known[0]), release_v_mps=float(known[1]),
                                      release_from=known[2], stop_a_m=ca, stop_b_m=cb,
                                      lateral_a_m=cya, lateral_b_m=cyb)
    ok = bool(success(shot, sa, sb, sheet, plan.target_m, tolerance_m))
    ref = _target_of(shot, sheet, plan)
    err = (sa if shot == "slide" else sb) - ref
    return ShotOutcome(shot=shot, mode=mode, plan=plan, release_x_m=float(x_rel),
                       release_v_mps=float(v_rel), stop_a_m=sa, stop_b_m=sb, lateral_a_m=ya,
                       lateral_b_m=yb, error_m=float(err), success=ok, mu_true=float(mu_true),
                       track=track, observation=observation)


# ------------------------------------------------------------------------------ arm mode
def arm_world_config(base: WorldConfig | None = None) -> WorldConfig:
    """The world for arm shots: the TCP is the gripper's jaw centre (the block's centre when
    held) instead of the XELA tool's pad, so the release line is planned for the block itself."""
    from robots.model import UR5Config
    from robots.sim_ur5 import JAW_CENTER_M

    T = np.eye(4)
    T[2, 3] = JAW_CENTER_M
    return replace(base or WorldConfig(), load_robot=True, ur5=UR5Config(tcp_offset=T))


def _deliver_with_arm(plan: ReleasePlan, mu_true: float, sheet: Sheet, *, alpha: float,
                      m_a_kg: float, m_b_kg: float, jitter_s: float, speed_scale: float,
                      grasp_offset_m: np.ndarray, b_offset_m: np.ndarray,
                      field_: FrictionField | None, seed: int,
                      world_config: WorldConfig | None, limits: ArmLimits | None,
                      record: bool, approach: bool = False, observe=None, on_frame=None):
    """Grasp a, accelerate along the lane (IK-planned line), open at t_r, measure the stops.

    approach=False starts the arm at the grasp pose (the bench: the grasp is not what is
    measured); approach=True comes down from above the block first.
    Returns (x_release, v_release, stop_a, stop_b, y_a, y_b, track, tcp_x, tcp_v): the simulated
    release (TCP x, block body velocity) and stops, then the arm's measured TCP x [m] and TCP
    velocity along the lane [m/s] at the release (what the robot itself knows).
    """
    from robots.errors import RobotError
    from robots.limits import ur5_limits
    from robots.planning import plan_line
    from robots.sim_ur5 import SimUR5

    limits = limits or arm_limits_for()
    cfg = arm_world_config(world_config)
    y0 = _lane_y(cfg)
    z_block = cfg.lane_size_m[2] + sheet.block_size_m / 2
    with World(seed, cfg) as world:
        if on_frame is not None:
            world.add_step_listener(on_frame, FRAME_PERIOD_S)
        world.set_surface(mu_true, alpha)
        a = world.add_block((sheet.start_m + grasp_offset_m[0], y0 + grasp_offset_m[1]),
                            mass_kg=m_a_kg, size_m=sheet.block_size_m, rgba=(0.1, 0.3, 0.9, 1))
        bodies = [a]
        if plan.shot != "slide":
            bodies.append(world.add_block((sheet.b_start_m + b_offset_m[0], y0 + b_offset_m[1]),
                                          mass_kg=m_b_kg, size_m=sheet.block_size_m))
        robot_limits = ur5_limits(tcp_speed_max_mps=limits.max_speed_mps + 0.05,
                                  tcp_accel_max_mps2=limits.max_accel_mps2)
        from robots.model import load_ur5
        from robots.kinematics import Kinematics

        model = load_ur5(cfg.ur5)
        kin = Kinematics(model)
        T_grasp = kin.fk(model.q_home)
        # Jaw centre 12 mm above the block's centre: lower, the jaw boxes (flange z 0.01-0.06 m)
        # would dig into the lane (measured: ~400 N on the hand's contact sum).
        T_grasp[:3, 3] = (sheet.start_m, y0, z_block + GRASP_ABOVE_CENTER_M)
        ik = kin.ik(T_grasp, model.q_home)
        if not ik.success:
            raise InfeasibleShotError(f"{plan.shot}: binding limit 'reach': the grasp point "
                                      f"{np.round(T_grasp[:3, 3], 3).tolist()} m is not reachable")
        try:
            if approach:
                robot = SimUR5(world, robot_limits)
                T_above = T_grasp.copy()
                T_above[2, 3] += 0.08
                robot.move_linear(T_above, 0.3, 1.0)
                robot.move_linear(T_grasp, 0.1, 0.5)
            else:
                robot = SimUR5(world, robot_limits, q_start=ik.q)
            world.step(20)
            held = robot.gripper_close()
            if held != a:
                raise RobotError(f"the jaws closed on {held!r}, not block a ({a})")
            v_cmd = plan.v_r_mps * speed_scale
            c = limits.cruise_m
            distance = v_cmd ** 2 / limits.accel_mps2 + 2 * c
            traj = plan_line(kin, robot.joints(), direction=(1.0, 0.0, 0.0), distance_m=distance,
                             speed_mps=v_cmd, accel_mps2=limits.accel_mps2, dt_s=1.0 / 1000.0,
                             limits=robot_limits)
        except Exception as exc:   # planner/safety limits are shot limits here
            from robots.errors import IKError, SafetyError
            if isinstance(exc, (SafetyError, IKError)):
                raise InfeasibleShotError(f"{plan.shot}: binding limit from the arm planner "
                                          f"(v_r = {plan.v_r_mps:.3f} m/s): {exc}") from exc
            raise
        t_r = v_cmd / limits.accel_mps2 + c / v_cmd + jitter_s
        t_r = float(np.clip(t_r, traj.t_s[0], traj.t_s[-1]))
        track: list | None = [] if record else None
        rel = robot.timed_release(traj, release_time_s=t_r)
        x_rel = float(rel.T_tcp[0, 3])
        v_obj = rel.object_velocity_mps
        v_rel = float(v_obj[0]) if np.all(np.isfinite(v_obj)) else float(rel.tcp_velocity_mps[0])
        tcp_v = float(rel.tcp_velocity_mps[0])
        t0 = world.time_s
        if track is not None:   # the arm's braking ran past the release: start the track there
            track.append([rel.time_s, x_rel, float(rel.T_tcp[1, 3])]
                         + ([sheet.b_start_m + b_offset_m[0], y0 + b_offset_m[1]]
                            if plan.shot != "slide" else [np.nan, np.nan]))
        _slide_until_rest(world, bodies, field_, track=track, t0=t0)
        states = world.block_states()
        if observe is not None:
            observe(world, robot)
    sa, ya = float(states[0].position_m[0]), float(states[0].position_m[1]) - y0
    if plan.shot == "slide":
        sb = yb = float("nan")
    else:
        sb, yb = float(states[1].position_m[0]), float(states[1].position_m[1]) - y0
    return (x_rel, v_rel, sa, sb, ya, yb, np.asarray(track if record else np.zeros((0, 5)), float),
            x_rel, tcp_v)


# ------------------------------------------------------------------------------ slide task
#: Relative difference between the arm's measured TCP speed at the release and the block's
#: speed just after the jaws open [-]. Measured on noiseless arm slides at 0.83 / 1.04 / 1.35 m/s:
#: the TCP reads 0.29 / 0.32 / 0.41 % fast; taken as an uncertainty of 0.4 %.
ARM_RELEASE_SPEED_REL_SIGMA = 0.004


def _slide_sigma_m(observation: ShotObservation, noise: NoiseModel, distance_m: float,
                   camera_sigma_m: float) -> float:
    """Standard deviation [m] of an observed slide (camera stop minus the known release point)
    around v^2 / (2 mu g) with the known release speed, for a given mu.

    What the robot does not know of its own release enters here. Block mode knows only the
    command: the speed error (2 s_v d), the grasp offset and the timing jitter's v dt are all
    unknown. The arm's measured TCP already contains its speed tracking and its timing; left
    are the grasp offset and the TCP-to-block speed difference at the opening. Both add the
    lane camera's error and the friction field's share (relative variation, half of it left
    after averaging along the slide).
    """
    d = max(float(distance_m), 0.0)
    v = observation.release_v_mps
    if observation.release_from.startswith("commanded"):
        speed_rel = noise.speed_rel_sigma
        x_sigma = math.hypot(noise.grasp_sigma_m, v * noise.release_jitter_s)
    else:
        speed_rel = ARM_RELEASE_SPEED_REL_SIGMA
        x_sigma = noise.grasp_sigma_m
    return math.sqrt((2.0 * speed_rel * d) ** 2 + x_sigma ** 2 + camera_sigma_m ** 2
                     + (noise.friction_rel_sigma * d / 2.0) ** 2)


@dataclass
class SlideStep:
    """One shot of the surface-aware slide task (lengths [m], lane coordinates).

    The decision: v_r_mps [m/s] commanded, predicted_m and interval_m its median stop and 5-95 %
    interval. What the cell observed, the belief update's only input: release_x_m,
    release_v_mps, release_from (the release as the robot knows it, `ShotObservation`),
    measured_stop_m and measured_error_m (a's stop by the lane camera, minus the target),
    observed_distance_m and sigma_m (the slide the belief was updated with, its standard
    deviation). The belief: mu_mean_before, mu_mean_after, mu_std_after [-].
    Simulation truth, for the report only: stop_m and error_m (a's stop from the simulator's
    state and its distance to the target), `outcome` (the whole `ShotOutcome`).
    """

    shot: int
    v_r_mps: float
    predicted_m: float
    interval_m: tuple[float, float]
    release_x_m: float
    release_v_mps: float
    release_from: str
    measured_stop_m: float
    measured_error_m: float
    observed_distance_m: float
    sigma_m: float
    mu_mean_before: float
    mu_mean_after: float
    mu_std_after: float
    stop_m: float
    error_m: float
    outcome: ShotOutcome = field(repr=False)
    belief_after: object = field(repr=False, default=None)   # the FrictionBelief after the shot

    def as_dict(self) -> dict:
        d = {k: v for k, v in vars(self).items() if k not in ("outcome", "belief_after")}
        d["mode"] = self.outcome.mode
        return d


def surface_aware_slides(mu_true: float, target_m: float, shots: int, belief, *,
                         sheet: Sheet, limits: ArmLimits, noise: NoiseModel = NoiseModel(),
                         seed: int = 0, mode: str = "block", alpha: float = 0.7,
                         refine: bool = False, measurement_sigma_m: float = 0.002,
                         tolerance_m: float = 0.01, progress=None) -> list[SlideStep]:
    """The surface-aware slide task: K slides to `target_m` on a surface of unknown friction.

    Each shot picks v_r by `reasoning.decision.choose_release` on the current belief (refined,
    if asked, by rollouts on the belief's mean friction), is executed (noise on), and what the
    cell observed of it updates the belief by Bayes (`FrictionBelief.update_slide`) for the
    next shot: the release as the robot knows it (measured TCP; the command in block mode) and
    a's stop measured by the lane camera (`ShotObservation`; sigma from `_slide_sigma_m` with
    `measurement_sigma_m` [m] for the camera).

    `mu_true` [-] is the simulated lane's friction: it goes to the executor and into the
    report (`SlideStep.stop_m`, `error_m`, `outcome`), never into a decision
    (tests/policies/test_slide_no_truth.py).
    """
    from reasoning.decision import choose_release

    def shoot(plan: ReleasePlan, shot_seed: int) -> ShotOutcome:
        """The cell: the one place that holds the true friction."""
        return execute_shot(plan, mu_true, sheet, alpha=alpha, noise=noise, seed=shot_seed,
                            mode=mode, limits=limits, tolerance_m=tolerance_m, measure=True)

    steps: list[SlideStep] = []
    rng = np.random.default_rng(seed)
    for k in range(int(shots)):
        decision = choose_release("slide", belief, alpha=alpha, limits=limits, sheet=sheet,
                                  target_m=target_m, tolerance_m=tolerance_m,
                                  sigma_m=noise.outcome_sigma_m(target_m - sheet.start_m))
        plan = decision.plan
        if refine:
            plan, _ = refine_release(plan, sheet, limits, alpha=alpha, mode=mode,
                                     mu=belief.mean)
        out = shoot(plan, int(rng.integers(2 ** 31)))
        seen = out.observation
        observed = seen.stop_a_m - seen.release_x_m
        sigma = _slide_sigma_m(seen, noise, observed, measurement_sigma_m)
        before = belief.mean
        belief = belief.update_slide(seen.release_v_mps, observed, sigma)
        steps.append(SlideStep(
            shot=k + 1, v_r_mps=plan.v_r_mps, predicted_m=decision.median_m,
            interval_m=decision.interval_m, release_x_m=seen.release_x_m,
            release_v_mps=seen.release_v_mps, release_from=seen.release_from,
            measured_stop_m=seen.stop_a_m, measured_error_m=seen.stop_a_m - target_m,
            observed_distance_m=observed, sigma_m=sigma, mu_mean_before=before,
            mu_mean_after=belief.mean, mu_std_after=belief.std, stop_m=out.stop_a_m,
            error_m=out.error_m, outcome=out, belief_after=belief))
        if progress is not None:
            progress(steps[-1])
    return steps
