"""SimUR5: the PyBullet arm tracks its plans, feels the surface, holds and releases, refuses unsafe commands."""

import numpy as np
import pybullet as p
import pytest

from robots.errors import SafetyError
from robots.planning import plan_line, trapezoid_profile
from robots.sim.world import G_MPS2, World, WorldConfig
from robots.sim_ur5 import SimUR5, jaw_tcp_config

SWIPE = dict(distance_m=0.3, speed_mps=0.25, accel_mps2=1.2)  # seed 001 Appendix A


@pytest.fixture(scope="module")
def tool_arm():
    """An arm holding the XELA-Sound tool, over a patch of mu 0.3 and 5e4 N/m."""
    world = World(seed=0)
    world.set_surface(0.3, 0.5, which="patch", stiffness_npm=5e4)
    robot = SimUR5(world)
    assert robot.pick_tool() == world.tool_id
    # held as designed: the tool's pad (bottom face centre) is the TCP
    T_tool = world.T_world_tool()
    pad = T_tool[:3, 3] - T_tool[:3, 2] * world.tool_pad_offset_m
    assert np.linalg.norm(pad - robot.tcp_pose()[:3, 3]) < 1e-3
    yield world, robot
    world.close()


def _swipe_start(world, robot, height_m):
    T = robot.tcp_pose()
    cx, cy = world.config.patch_center_xy_m
    T[:3, :3] = robot.kin.fk(robot.model.q_home)[:3, :3]
    T[:3, 3] = (cx - 0.15, cy, world.patch_top_z_m + height_m)
    return T


def _cruise(log):
    prof = trapezoid_profile(SWIPE["distance_m"], SWIPE["speed_mps"], SWIPE["accel_mps2"], 1e-3)
    t0, t1 = prof.t_accel_s, prof.t_accel_s + prof.t_cruise_s
    return (log.t_s > t0 + 0.02) & (log.t_s < t1)


def test_swipe_stays_on_the_line_and_holds_the_paper_speed(tool_arm):
    world, robot = tool_arm
    T0 = _swipe_start(world, robot, 0.01)  # 1 cm above the patch: position-controlled
    log = robot.swipe(T0, (1, 0, 0), **SWIPE)
    pos = log.positions_m  # measured from the simulated tcp link, every 1 ms
    off_line = np.linalg.norm(pos[:, 1:] - T0[1:3, 3], axis=1)
    assert off_line.max() < 1e-3
    assert pos[-1, 0] - pos[0, 0] == pytest.approx(0.3, abs=1e-3)
    speed = np.linalg.norm(log.v_tcp_mps[_cruise(log)], axis=1)
    assert np.all(np.abs(speed - 0.25) < 0.05 * 0.25)
    assert not log.in_contact and np.isnan(log.press_n).all()


@pytest.mark.slow
def test_force_held_swipe_presses_at_the_commanded_force_and_feels_friction(tool_arm):
    world, robot = tool_arm
    T0 = _swipe_start(world, robot, 0.01)
    log = robot.swipe(T0, (1, 0, 0), **SWIPE, force_n=4.0)
    cruise = _cruise(log)
    normal = log.normal_force_n[cruise]
    assert log.contact[cruise].all()
    assert np.abs(normal - 4.0).max() < 0.05 * 4.0
    # Coulomb: tangential / normal is the patch's mu, friction opposes the motion (+x).
    assert np.median(log.friction_force_n[cruise] / normal) == pytest.approx(0.3, rel=0.03)
    assert np.all(log.wrench[cruise, 0] < 0)
    assert np.all(np.abs(log.positions_m[cruise, 1] - T0[1, 3]) < 1e-3)
    assert log.extra["stiffness_npm"] == pytest.approx(5e4, rel=0.1)
    speed = log.sliding_speed_mps[cruise]
    assert np.all(np.abs(speed - 0.25) < 0.05 * 0.25)


@pytest.mark.slow
def test_friction_is_the_same_in_every_sliding_direction(tool_arm):
    world, robot = tool_arm
    T0 = _swipe_start(world, robot, 0.01)
    T0[:3, 3] += (0.0, -0.1, 0.0)
    log = robot.swipe(T0, (1, 1, 0), 0.15, 0.25, 1.2, force_n=3.0)
    steady = (log.t_s > 0.25) & (log.t_s < 0.55)
    ratio = log.friction_force_n[steady] / log.normal_force_n[steady]
    assert np.median(ratio) == pytest.approx(0.3, rel=0.02)  # the friction cone, not a pyramid
    f_dir = log.wrench[steady, :2] / np.linalg.norm(log.wrench[steady, :2], axis=1, keepdims=True)
    assert np.all(f_dir @ np.array([1, 1]) / np.sqrt(2) < -0.99)  # opposes the motion


@pytest.mark.parametrize("threshold_n", [2.0, 10.0])
def test_move_until_contact_stops_just_above_the_threshold(tool_arm, threshold_n):
    world, robot = tool_arm
    robot.move_linear(_swipe_start(world, robot, 0.01), 0.1, 0.5)
    res = robot.move_until_contact((0, 0, -1), speed_mps=0.01, force_threshold_n=threshold_n,
                                   max_distance_m=0.03)
    assert res.contacted
    assert threshold_n <= res.force_n <= 1.2 * threshold_n
    assert robot.tcp_wrench()[2] == pytest.approx(res.force_n, rel=0.05)  # the surface pushes up
    assert res.distance_m == pytest.approx(0.01 + res.force_n / 5e4, abs=3e-4)
    assert res.T_tcp[2, 3] < world.patch_top_z_m


def test_move_until_contact_in_free_space_reports_no_contact(tool_arm):
    world, robot = tool_arm
    robot.move_linear(_swipe_start(world, robot, 0.05), 0.1, 0.5)
    res = robot.move_until_contact((0, 0, -1), 0.02, 5.0, max_distance_m=0.02)
    assert not res.contacted and abs(res.force_n) < 1e-6
    assert res.distance_m == pytest.approx(0.02, abs=1e-4)


def _unchanged(world, robot, call):
    q, t = robot.joints(), world.time_s
    with pytest.raises(SafetyError) as exc:
        call()
    assert np.array_equal(robot.joints(), q) and world.time_s == t  # nothing moved, no step
    return str(exc.value)


def test_unsafe_commands_are_refused_before_anything_moves(tool_arm):
    world, robot = tool_arm
    T = robot.tcp_pose()
    far = T.copy()
    far[:3, 3] = (1.5, 0.0, 0.3)
    msg = _unchanged(world, robot, lambda: robot.move_linear(far, 0.1, 0.5))
    lim = robot.limits
    assert "1.5" in msg and f"reach limit {lim.reach_radius_m:.3f} m" in msg
    nan = T.copy()
    nan[0, 3] = np.nan
    assert "NaN" in _unchanged(world, robot, lambda: robot.move_linear(nan, 0.1, 0.5))
    too_fast = lim.tcp_speed_max_mps + 1.0
    msg = _unchanged(world, robot, lambda: robot.move_linear(T, too_fast, 0.5))
    assert f"{too_fast:g} m/s" in msg and f"{lim.tcp_speed_max_mps:g} m/s" in msg
    too_hard = lim.force_max_n + 15.0
    msg = _unchanged(world, robot, lambda: robot.swipe(T, (1, 0, 0), 0.3, 0.25, 1.2, force_n=too_hard))
    assert f"{too_hard:g}" in msg and f"{lim.force_max_n:g} N" in msg
    msg = _unchanged(world, robot, lambda: robot.move_until_contact((0, 0, -1), 0.5, 5.0, 0.02))
    assert "0.5 m/s" in msg and "0.1 m/s" in msg
    msg = _unchanged(world, robot, lambda: robot.move_joints([0, 0, 0, 0, 0, 4.0]))
    assert "4.0000 rad" in msg and "3.1416" in msg
    msg = _unchanged(world, robot, lambda: robot.swipe(T, (1, 0, 0), 0.3, 0.25, 1.2, force_n=np.nan))
    assert "nan" in msg.lower()


def test_context_manager_stops_the_arm_and_reraises(tool_arm):
    world, robot = tool_arm
    with pytest.raises(RuntimeError, match="policy bug"):
        with robot:
            raise RuntimeError("policy bug")
    q = robot.joints()
    world.step(50)
    assert np.abs(robot.joints() - q).max() < 1e-4  # holding still


def _block_arm(seed=0, mu=0.3):
    world = World(seed=seed, config=WorldConfig(ur5=jaw_tcp_config()))
    world.set_surface(mu, 0.5)
    robot = SimUR5(world)
    block = world.add_block((0.40, 0.35), jitter_m=0.002)
    world.step(20)
    T = robot.grasp_pose_for(block)
    above = T.copy()
    above[2, 3] += 0.06
    robot.move_linear(above, 0.2, 1.0)
    robot.move_linear(T, 0.1, 0.5)
    assert robot.gripper_close() == block
    return world, robot, block


def _relative(robot, block):
    pos, _ = p.getBasePositionAndOrientation(block, physicsClientId=robot.world.client)
    T = robot.tcp_pose()
    return T[:3, :3].T @ (np.asarray(pos) - T[:3, 3])


def test_gripper_holds_the_block_through_a_move_and_lets_go_on_open():
    world, robot, block = _block_arm()
    with world:
        z_rest = world.body_state(block).position_m[2]
        rel0 = _relative(robot, block)
        T = robot.tcp_pose()
        T[:3, 3] += (0.05, -0.05, 0.06)
        robot.move_linear(T, 0.2, 1.0)
        assert np.linalg.norm(_relative(robot, block) - rel0) < 1e-3
        assert world.body_state(block).position_m[2] > z_rest + 0.055
        robot.gripper_open()
        assert robot.held is None
        world.step(400)
        state = world.body_state(block)
        assert state.position_m[2] == pytest.approx(z_rest, abs=1e-3)  # fell back onto the lane
        assert state.speed_mps < 1e-3


def _shot(seed):
    world, robot, block = _block_arm(seed=seed, mu=0.3)
    with world:
        # Triangular profile: the gripper peaks at sqrt(a d) = 0.632 m/s at mid-line.
        traj = plan_line(robot.kin, robot.joints(), direction=(1, 0, 0), distance_m=0.2,
                         speed_mps=1.0, accel_mps2=2.0, dt_s=1 / 125, limits=robot.limits)
        k = len(traj) // 2
        res = robot.timed_release(traj, release_index=k)
        x_release = res.object_position_m
        world.settle(max_time_s=3.0)
        return traj, k, res, x_release, world.body_state(block).position_m.copy()


@pytest.mark.slow
def test_timed_release_lets_go_at_the_planned_point_with_the_gripper_speed_and_same_seed_same_shot():
    traj, k, res, x_release, x_stop = _shot(seed=5)
    assert res.index == k and res.time_s == pytest.approx(traj.t_s[k], abs=1e-3)
    assert np.linalg.norm(res.T_tcp[:3, 3] - traj.T_tcp[k, :3, 3]) < 1e-3
    v_tcp = res.tcp_velocity_mps[0]
    assert v_tcp == pytest.approx(np.sqrt(2.0 * 0.2) * (1 - abs(traj.t_s[k] - 0.3162) / 0.3162),
                                  rel=0.03)
    assert res.object_velocity_mps[0] == pytest.approx(v_tcp, rel=0.02)
    # From the release the block slides v^2 / (2 mu g) and stops (Eq. 16 of seed 001).
    slide = x_stop[0] - x_release[0]
    assert slide == pytest.approx(res.object_velocity_mps[0] ** 2 / (2 * 0.3 * G_MPS2), rel=0.03)
    assert abs(x_stop[1] - x_release[1]) < 2e-3
    *_, x_again = _shot(seed=5)
    assert np.array_equal(x_stop, x_again)  # same seed, same world, same outcome, bit for bit
    *_, x_other = _shot(seed=6)  # another seed jitters the block placement
    assert not np.array_equal(x_stop, x_other)


def test_timed_release_refuses_a_time_outside_the_trajectory():
    world, robot, block = _block_arm()
    with world:
        traj = plan_line(robot.kin, robot.joints(), direction=(1, 0, 0), distance_m=0.1,
                         speed_mps=0.5, accel_mps2=2.0, dt_s=1 / 125, limits=robot.limits)
        msg = _unchanged(world, robot, lambda: robot.timed_release(traj, release_time_s=5.0))
        assert "5.0 s" in msg and f"{traj.t_s[-1]:g}" in msg
        assert robot.held == block
