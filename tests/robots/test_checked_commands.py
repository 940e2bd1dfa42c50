"""One place checks every command (issue 26 item 1): `robots.interface.Robot` checks and plans,
a backend only executes, so the simulated arm, the ur_rtde arm (against the fake controller)
and the checking robot of the dry run refuse the same command with the same message, and
none of them moves for it."""

import numpy as np
import pytest

from robots.errors import SafetyError
from robots.planning import JointTrajectory, plan_joint_move

try:
    from fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR

MOTION_CALLS = {"moveL", "moveJ", "speedL", "speedJ", "servoJ", "servoL", "forceMode", "moveUntilContact"}


@pytest.fixture(scope="module")
def backends():
    """The three backends at the UR5's home pose, same model (XELA-Sound TCP) and limits."""
    from robots.checking import CheckingRobot
    from robots.kinematics import Kinematics
    from robots.model import load_ur5
    from robots.rtde_ur5 import RtdeUR5
    from robots.sim.world import World
    from robots.sim_ur5 import SimUR5

    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home, surface_z_m=0.05)
    rtde = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm), gripper=FakeGripper(arm))
    world = World(seed=0)
    sim = SimUR5(world)
    checking = CheckingRobot(q_start=model.q_home, surface_z_m=0.05)
    yield {"sim": sim, "rtde": rtde, "checking": checking}, arm
    world.close()


def _commands(robot):
    """Unsafe or malformed commands, each with what makes it so."""
    T = robot.kin.fk(robot.model.q_home)
    T[:3, 3] = (0.45, -0.2, 0.06)
    nan, far, low = T.copy(), T.copy(), T.copy()
    nan[0, 3] = np.nan
    far[:3, 3] = (1.5, 0.0, 0.3)
    low[2, 3] = -0.2
    lim = robot.limits
    q0 = np.asarray(robot.model.q_home, float)
    away = plan_joint_move(robot.kin, q0 + 0.1, q0 + 0.2, speed_radps=0.5, accel_radps2=1.0)
    too_fast_traj = JointTrajectory(np.array([0.0, 0.01]), np.stack([q0, q0 + 0.5]),
                                    np.stack([np.zeros(6), np.full(6, 50.0)]), np.stack([T, T]))
    return {
        "NaN target": lambda: robot.move_linear(nan, 0.1, 0.5),
        "out of reach": lambda: robot.move_linear(far, 0.1, 0.5),
        "too fast a line": lambda: robot.move_linear(T, lim.tcp_speed_max_mps + 1.0, 0.5),
        "a joint beyond its limit": lambda: robot.move_joints([0, 0, 0, 0, 0, 4.0]),
        "too fast an approach": lambda: robot.move_until_contact((0, 0, -1), 0.5, 5.0, 0.02),
        "a contact threshold above the force limit": lambda: robot.move_until_contact(
            (0, 0, -1), 0.01, lim.force_max_n + 1.0, 0.02),
        "a press above the force limit": lambda: robot.swipe(T, (1, 0, 0), 0.3, 0.25, 1.2,
                                                             force_n=lim.force_max_n + 15.0),
        "a NaN press": lambda: robot.swipe(T, (1, 0, 0), 0.3, 0.25, 1.2, force_n=np.nan),
        "a swipe along the tool axis": lambda: robot.swipe(T, (0, 0, 1), 0.3, 0.25, 1.2, force_n=2.0),
        "a swipe under the floor": lambda: robot.swipe(low, (1, 0, 0), 0.3, 0.25, 1.2),
        "a swipe line out of reach": lambda: robot.swipe(T, (1, 0, 0), 0.99, 0.25, 1.2),
        "a trajectory away from the arm": lambda: robot.follow(away),
        "a trajectory beyond the joint speeds": lambda: robot.follow(too_fast_traj),
        "a release without its time": lambda: robot.timed_release(away),
    }


def test_every_backend_refuses_the_same_command_with_the_same_message(backends):
    robots, arm = backends
    messages = {}
    for name, robot in robots.items():
        q_before = np.array(robot.joints())
        for what, command in _commands(robot).items():
            with pytest.raises(SafetyError) as err:
                command()
            messages.setdefault(what, {})[name] = str(err.value)
        assert np.allclose(robot.joints(), q_before, atol=1e-9), name      # nothing moved
    assert not set(arm.names()) & MOTION_CALLS                             # nothing sent to the controller
    assert robots["checking"].commands == []                               # nothing recorded as run
    for what, by_backend in messages.items():
        assert len(set(by_backend.values())) == 1, (what, by_backend)
    # the messages say what was wrong (a few spot checks)
    assert "NaN" in messages["NaN target"]["sim"]
    assert "perpendicular to the tool axis" in messages["a swipe along the tool axis"]["rtde"]
    assert "move_joints(trajectory.q[0]) first" in messages["a trajectory away from the arm"]["sim"]
