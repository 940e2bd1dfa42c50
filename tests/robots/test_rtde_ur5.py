"""RtdeUR5 against a fake of ur_rtde: the expected calls for a swipe, nothing sent when unsafe.

No UR5 or URSim is reachable here; the fake (fake_rtde.py) records calls and plays an ideal arm.
"""

import numpy as np
import pytest

from robots.errors import RobotError, SafetyError
from robots.kinematics import Kinematics
from robots.model import T_BASELINK_URBASE, load_ur5
from robots.planning import plan_line
from robots.rtde_ur5 import RtdeUR5, matrix_to_pose_vector, pose_vector_to_matrix

try:
    from fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeRtdeFailure, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeRtdeFailure, FakeUR

SURFACE_Z_M = 0.05


def _robot(**arm_kwargs):
    model = load_ur5()
    arm_kwargs.setdefault("surface_z_m", SURFACE_Z_M)
    arm = FakeUR(Kinematics(model), model.q_home, **arm_kwargs)
    gripper = FakeGripper(arm)
    robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm), gripper=gripper)
    return robot, arm, gripper


def _start(robot, height_m=0.01):
    T = robot.tcp_pose()
    T[:3, 3] = (0.45, -0.2, SURFACE_Z_M + height_m)
    return T


def test_pose_vectors_round_trip_and_frames_follow_the_ur_base_convention():
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = np.concatenate([rng.uniform(-1, 1, 3), rng.normal(size=3)])
        v[3:] *= rng.uniform(0.1, 3.1) / np.linalg.norm(v[3:])
        T = pose_vector_to_matrix(v)
        assert np.allclose(pose_vector_to_matrix(matrix_to_pose_vector(T)), T, atol=1e-9)
    robot, arm, _ = _robot()
    # The UR controller's Base is base_link turned by pi about z: x and y flip sign.
    assert np.allclose(robot.tcp_pose(), np.asarray(T_BASELINK_URBASE) @ arm.T_ub)
    assert np.allclose(robot.tcp_pose(), robot.kin.fk(arm.q), atol=1e-9)
    assert arm.names() == ["setTcp"]
    assert arm.calls[0][1][0] == pytest.approx([0, 0, 0.14, 0, 0, 0])  # the model's tool offset


@pytest.mark.slow
def test_force_held_swipe_sends_the_expected_ur_rtde_calls():
    robot, arm, _ = _robot()
    T0 = _start(robot)
    log = robot.swipe(T0, (1, 0, 0), 0.3, 0.25, 1.2, force_n=5.0)
    names = arm.names()
    i_force = names.index("forceMode")
    i_stop_force = names.index("forceModeStop")
    # approach: two moveL, then zero the F/T sensor and speedL down until the threshold
    assert names[1:3] == ["moveL", "moveL"] and names[3] == "zeroFtSensor"
    assert "speedStop" in names[3:i_force]
    # forceMode compliant along the tool z only, pressing 5 N along it
    _, (task, selection, wrench, ftype, limits) = arm.calls[i_force]
    assert selection == [0, 0, 1, 0, 0, 0] and wrench == [0, 0, 5.0, 0, 0, 0] and ftype == 2
    # the swipe: one speedL per 2 ms period inside initPeriod/waitPeriod, then stop, lift
    swipe = arm.calls[i_force + 1:i_stop_force]
    speedl = [c for c in swipe if c[0] == "speedL"]
    assert [c[0] for c in swipe[:3]] == ["initPeriod", "speedL", "waitPeriod"]
    assert len(speedl) == len(log) == pytest.approx(1.408 / 0.002, abs=3)
    xd = np.array([c[1][0] for c in speedl])
    assert xd[:, 0].min() == pytest.approx(-0.25)  # +x in base_link is -x in UR Base
    assert np.allclose(xd[:, 1:], 0.0)
    assert names[i_stop_force - 1] == "speedStop" and names[-1] == "moveL"
    # what came back: 0.3 m along x at the pressed depth, 5 N normal, friction against motion
    assert log.positions_m[-1, 0] - log.positions_m[0, 0] == pytest.approx(0.3, abs=2e-3)
    assert np.allclose(log.normal_force_n[10:], 5.0)
    assert np.allclose(log.friction_force_n[10:-10], 0.4 * 5.0)
    assert log.source == "ur_rtde" and log.contact[10:].all()


def test_position_swipe_uses_speedL_without_force_mode():
    robot, arm, _ = _robot(surface_z_m=None)
    log = robot.swipe(_start(robot, 0.05), (0, 1, 0), 0.2, 0.25, 1.2)
    assert "forceMode" not in arm.names() and "zeroFtSensor" not in arm.names()
    assert not log.in_contact and np.isnan(log.press_n).all()
    assert log.positions_m[-1, 1] - log.positions_m[0, 1] == pytest.approx(0.2, abs=2e-3)


@pytest.mark.parametrize("bad, words", [
    (dict(force_n=45.0), ["45", "30 N"]),
    (dict(speed_mps=3.0), ["3 m/s", "limit"]),
    (dict(T_start="far"), ["beyond the reach limit"]),
    (dict(T_start="nan"), ["NaN"]),
    (dict(direction=(0, 0, 1)), ["perpendicular"]),
])
def test_unsafe_swipe_is_refused_and_nothing_is_sent(bad, words):
    robot, arm, _ = _robot()
    T0 = _start(robot)
    kwargs = dict(T_start=T0, direction=(1, 0, 0), distance_m=0.3, speed_mps=0.25,
                  accel_mps2=1.2, force_n=5.0)
    kwargs.update(bad)
    if isinstance(kwargs["T_start"], str) and kwargs["T_start"] == "far":
        kwargs["T_start"] = T0.copy()
        kwargs["T_start"][:3, 3] = (1.6, 0.0, 0.2)
    elif isinstance(kwargs["T_start"], str):
        kwargs["T_start"] = T0.copy()
        kwargs["T_start"][1, 3] = np.nan
    with pytest.raises(SafetyError) as exc:
        robot.swipe(**kwargs)
    assert all(w in str(exc.value) for w in words), str(exc.value)
    assert arm.names() == ["setTcp"]  # not one command reached the controller


def test_move_until_contact_stops_when_the_force_passes_the_threshold():
    robot, arm, _ = _robot()
    robot.move_linear(_start(robot, 0.01), 0.1, 0.5)
    res = robot.move_until_contact((0, 0, -1), 0.01, 8.0, 0.03)
    assert res.contacted and 8.0 <= res.force_n <= 8.0 + 2e4 * 0.01 * 0.002 + 1e-9
    assert res.distance_m == pytest.approx(0.01 + 8.0 / 2e4, abs=3e-5)
    assert arm.names()[-1] == "speedStop"


@pytest.mark.slow
def test_an_exception_mid_swipe_stops_force_mode_and_the_arm():
    robot, arm, _ = _robot(fail_on={"speedL": 700})  # ~530 approach periods, then the swipe
    with pytest.raises(FakeRtdeFailure):
        with robot:
            robot.swipe(_start(robot), (1, 0, 0), 0.3, 0.25, 1.2, force_n=5.0)
    names = arm.names()
    failed = [i for i, c in enumerate(arm.calls) if c[0] == "speedL"][699]
    assert "forceMode" in names[:failed]
    assert "forceModeStop" in names[failed:] and "speedStop" in names[failed:]
    assert names[-1] == "stopScript"


def test_timed_release_servos_the_trajectory_and_opens_at_the_index():
    robot, arm, gripper = _robot()
    traj = plan_line(robot.kin, robot.joints(), direction=(1, 0, 0), distance_m=0.2,
                     speed_mps=1.0, accel_mps2=2.0, dt_s=1 / 125, limits=robot.limits)
    k = len(traj) // 2
    res = robot.timed_release(traj, release_index=k)
    servo = [c for c in arm.calls if c[0] == "servoJ"]
    assert len(servo) == pytest.approx(traj.duration_s / 0.002, abs=2)
    assert gripper.events == [("open", round(traj.t_s[k] / 0.002) + 1)]
    assert res.index == k and np.linalg.norm(res.T_tcp[:3, 3] - traj.T_tcp[k, :3, 3]) < 2e-3
    assert res.tcp_velocity_mps[0] == pytest.approx(np.sqrt(2.0 * 0.2), rel=0.05)
    assert arm.names()[-1] == "servoStop"
    with pytest.raises(SafetyError, match="9.0 s is outside the trajectory"):
        robot.timed_release(traj, release_time_s=9.0)


def test_gripper_commands_without_a_gripper_say_what_to_pass():
    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home)
    robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm))
    with pytest.raises(RobotError, match="gripper="):
        robot.gripper_open()
