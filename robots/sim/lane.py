"""The simulated lane: a curling shot executed in PyBullet (issue 8; seed 001, Sec. V-B, Fig. 9).

One shot = put block a at the grasp point (and b at the house's front edge for a raise or a
takeout), deliver a at the planned release (x_r, v_r), let the blocks slide on the lane with the
surface's TRUE friction, and read where they stop from the simulator state (`ShotOutcome`: the
simulation's truth, for reports and for rollouts on a believed friction). With `measure=True`
the shot also returns what a real cell would know of it (`robots.cell.ShotLog`): the release as
the robot knows it and the overhead lane camera's image once the blocks rest, with the arm moved
out of the view. The stops are measured from that image in `policies.outcome.observe_shot`.

`robots.sim.cell.SimCell.shoot` is the seam's door to this module; `LaneModel` is the same
simulator used as a *model* by the planner's rollouts (`policies.curling.refine_release`), on a
BELIEVED friction, handed in from app/.

Two delivery modes, and every outcome says which one ran:

- "arm": the SimUR5 grasps a, follows an IK-planned straight line (`robots.shot.deliver_release`,
  the delivery the real cell shares; `robots.planning.plan_line`:
  trapezoidal profile, joint position/speed limits checked before anything moves) and opens the
  gripper at t_r (`Robot.timed_release`). A planner `SafetyError` (e.g. the elbow's 180 deg/s)
  becomes an `InfeasibleShotError` naming that limit.
- "block": a is given the planned release state directly in the World (position x_r, velocity
  v_r), the "if the arm is not ready" fallback of the brief, and the fast mode the refinement
  rollouts use.

Noise model (`robots.cell.NoiseModel`, all seeded by the trial's rng, off with
`NoiseModel.off()`): release-timing jitter (the gripper opens `N(0, jitter)` s late/early: in the
cruise that moves x_r by v dt), gripper velocity error (relative, `N(0, s_v)` on v_r), block
placement error (a in the gripper and b on the lane, along and across the line), and friction
varying along the lane (mu(x) = mu_true (1 + delta(x)), delta a smooth random field of relative
standard deviation `friction_rel_sigma` and correlation length ~`friction_corr_m`, applied per
block as it slides).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from reasoning.errors import ConfigError, InfeasibleShotError
from reasoning.shots import ArmLimits, ReleasePlan, Sheet, success
from robots.cell import LaneView, NoiseModel, ShotLog, clear_view
from robots.sim.world import World, WorldConfig

__all__ = ["BLOCK_RGBA", "FrictionField", "LaneModel", "ShotOutcome", "arm_limits_for", "arm_world_config",
           "execute_shot", "lane_across", "lane_view", "sheet_for_world", "simulate_release"]

MODES = ("arm", "block")
#: Colours (rgba) of the delivered block a and the target block b, as the lane camera finds them.
BLOCK_RGBA = {"a": (0.1, 0.3, 0.9, 1), "b": (0.8, 0.1, 0.1, 1)}

#: Simulated time between video frames [s] (25 frames per second of simulated time).
FRAME_PERIOD_S = 0.04
#: Height of the jaw centre above the held block's centre [m] (see `_deliver_with_arm`).
GRASP_ABOVE_CENTER_M = 0.012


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


@dataclass
class ShotOutcome:
    """What one executed shot did, read from the simulator (lane coordinates s = world x [m]).

    Simulation truth: for reports, for the analytic-vs-simulator checks and for rollouts on a
    BELIEVED friction (`refine_release`). A decision about the real lane reads `log` (through `policies.outcome.observe_shot`).

    mode: "arm" or "block" (how a was delivered). plan: the release that was commanded.
    release_x_m / release_v_mps: a's state at the release in the simulator (after noise): the
        TCP x and the block body's velocity just after opening (arm), the noisy state given to
        the block (block).
    stop_a_m / stop_b_m: where the blocks stopped (NaN b for a slide); lateral_*: their y [m].
    error_m: slide: stop_a - target; raise: stop_b - tee; takeout: stop_b - house exit.
    success: by `reasoning.shots.success`. mu_true: the lane's friction.
    track: (t [s], x_a, y_a, x_b, y_b) samples for plots.
    log: what the cell knows of the shot (`execute_shot(..., measure=True)`): the release as the
        robot knows it and the lane camera's image at rest (`robots.cell.ShotLog`), else None.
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
    log: ShotLog | None = field(repr=False, default=None)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("track")
        d.pop("log", None)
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


def lane_across(config: WorldConfig | None = None) -> tuple[float, float]:
    """The lane across its length: centre line y [m] and width [m] (the along-lane geometry is
    `sheet_for_world`'s); one home for both, the world's config."""
    cfg = config or WorldConfig()
    return _lane_y(cfg), float(cfg.lane_size_m[1])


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
                            rgba=BLOCK_RGBA["a"])
        bodies = [a]
        if shot != "slide":
            bodies.append(world.add_block((sheet.b_start_m + b_offset_m[0], y0 + b_offset_m[1]),
                                          mass_kg=m_b_kg, size_m=sheet.block_size_m,
                                          rgba=BLOCK_RGBA["b"]))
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
            lane camera's image at rest (`ShotLog`; the stops: `policies.outcome.observe_shot`).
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
            if robot is not None:
                clear_view(robot)
            seen["image"], seen["view"] = world.render_camera("lane"), lane_view(world)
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
    log = None
    if measure:
        colors = {k: BLOCK_RGBA[k][:3] for k in (("a",) if shot == "slide" else ("a", "b"))}
        log = ShotLog(release_x_m=float(known[0]), release_v_mps=float(known[1]), release_from=known[2],
                      lane_image=seen["image"], lane_view=seen["view"], colors=colors)
    ok = bool(success(shot, sa, sb, sheet, plan.target_m, tolerance_m))
    ref = _target_of(shot, sheet, plan)
    err = (sa if shot == "slide" else sb) - ref
    return ShotOutcome(shot=shot, mode=mode, plan=plan, release_x_m=float(x_rel),
                       release_v_mps=float(v_rel), stop_a_m=sa, stop_b_m=sb, lateral_a_m=ya,
                       lateral_b_m=yb, error_m=float(err), success=ok, mu_true=float(mu_true),
                       track=track, log=log)


# ------------------------------------------------------------------------------ arm mode
def arm_world_config(base: WorldConfig | None = None) -> WorldConfig:
    """The world for arm shots: the TCP is the gripper's jaw centre (the block's centre when
    held) instead of the XELA tool's pad, so the release line is planned for the block itself."""
    from robots.sim_ur5 import jaw_tcp_config

    return replace(base or WorldConfig(), load_robot=True, ur5=jaw_tcp_config())


def _deliver_with_arm(plan: ReleasePlan, mu_true: float, sheet: Sheet, *, alpha: float,
                      m_a_kg: float, m_b_kg: float, jitter_s: float, speed_scale: float,
                      grasp_offset_m: np.ndarray, b_offset_m: np.ndarray,
                      field_: FrictionField | None, seed: int,
                      world_config: WorldConfig | None, limits: ArmLimits | None,
                      record: bool, approach: bool = False, observe=None, on_frame=None):
    """Grasp a, accelerate along the lane and open at t_r (`robots.shot.deliver_release`, the
    delivery both cells share), then step the blocks until they rest and measure the stops.

    approach=False starts the arm at the grasp pose (the bench: the grasp is not what is
    measured); approach=True comes down from above the block first.
    Returns (x_release, v_release, stop_a, stop_b, y_a, y_b, track, tcp_x, tcp_v): the simulated
    release (TCP x, block body velocity) and stops, then the arm's measured TCP x [m] and TCP
    velocity along the lane [m/s] at the release (what the robot itself knows).
    """
    from robots.errors import IKError, RobotError, SafetyError
    from robots.limits import ur5_limits
    from robots.shot import ReleaseLine, deliver_release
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
                            mass_kg=m_a_kg, size_m=sheet.block_size_m, rgba=BLOCK_RGBA["a"])
        bodies = [a]
        if plan.shot != "slide":
            bodies.append(world.add_block((sheet.b_start_m + b_offset_m[0], y0 + b_offset_m[1]),
                                          mass_kg=m_b_kg, size_m=sheet.block_size_m,
                                          rgba=BLOCK_RGBA["b"]))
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

        def check_held(held) -> None:
            if held != a:
                raise RobotError(f"the jaws closed on {held!r}, not block a ({a})")

        above = T_grasp.copy()
        above[2, 3] += 0.08
        line = ReleaseLine(speed_mps=plan.v_r_mps * speed_scale, accel_mps2=limits.accel_mps2,
                           cruise_m=limits.cruise_m, lead_s=-jitter_s, dt_s=1.0 / 1000.0)
        try:
            robot = SimUR5(world, robot_limits) if approach else SimUR5(world, robot_limits, q_start=ik.q)
            _, rel = deliver_release(robot, line, check_held=check_held, before_grasp=lambda: world.step(20),
                                        approach=((above, 0.3, 1.0), (T_grasp, 0.1, 0.5)) if approach else ())
        except (SafetyError, IKError) as exc:   # planner/safety limits are shot limits here
            raise InfeasibleShotError(f"{plan.shot}: binding limit from the arm planner "
                                      f"(v_r = {plan.v_r_mps:.3f} m/s): {exc}") from exc
        track: list | None = [] if record else None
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


# ------------------------------------------------------------------------------ the planner's model
@dataclass(frozen=True)
class LaneModel:
    """This simulator as the planner's model of a lane: noiseless rollouts of a release on a
    BELIEVED friction (`policies.curling.refine_release`). Legitimate on a real cell too: it
    never reads a surface, only the friction it is given."""

    mode: str = "block"
    world_config: WorldConfig | None = None

    def stops(self, plan: ReleasePlan, mu: float, sheet: Sheet, limits: ArmLimits, *, alpha: float,
              m_a_kg: float, m_b_kg: float) -> tuple[float, float]:
        """(stop_a, stop_b) [m] of `plan` on friction `mu` (stop_b NaN for a slide)."""
        out = execute_shot(plan, mu, sheet, alpha=alpha, m_a_kg=m_a_kg, m_b_kg=m_b_kg,
                           noise=NoiseModel.off(), mode=self.mode, world_config=self.world_config,
                           limits=limits)
        return out.stop_a_m, out.stop_b_m


def lane_view(world: World) -> LaneView:
    """What the lane camera of `world` knows of itself and the lane: nominal intrinsics (the
    ChArUco routine recovers the simulated main camera's K within 0.2 %, and both cameras are the
    same pinhole model, so the lane camera is not recalibrated in simulation), the surveyed
    fiducials, the block-top plane and the lane's centre line."""
    cam = world.camera_config("lane")
    return LaneView(K=world.camera_K_of("lane"), dist=np.zeros(5), width_px=cam.width_px, height_px=cam.height_px,
                    fiducial_poses=world.lane_fiducial_poses(), fiducial_marker_m=world.lane_fiducial_marker_m,
                    block_top_z_m=world.lane_top_z_m + world.config.block_size_m,
                    lane_y_m=_lane_y(world.config))
