"""An unreachable UR controller is a one-line error naming host, port and what to check (issue 16
item 8), never ur_rtde's RuntimeError traceback; the controller's speed slider and safety mode
are read before a fast shot (item 6). Network traffic only to 127.0.0.1."""

import socket

import pytest

from app.cli import main
from reasoning.errors import CurlbotError
from robots.errors import SafetyError
from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.real.errors import RobotUnreachableError
from robots.rtde_ur5 import RTDE_PORT, RtdeUR5, connect_rtde

from fake_xela import free_port

try:
    from fake_rtde import FakeControl, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeReceive, FakeUR

UR_RTDE_REFUSED = "Error: Could not connect to: 127.0.0.1 at 30004, verify the IP"   # ur_rtde 1.6's words


class _Listener:
    """A TCP port on 127.0.0.1 that accepts connections (and says nothing): the probe passes."""

    def __enter__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        return self

    def __exit__(self, *exc):
        self.sock.close()
        return False


def _port_open(port):
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


def test_nothing_listening_is_a_clear_error_naming_host_port_and_what_to_check():
    port = free_port()
    with pytest.raises(RobotUnreachableError) as info:
        connect_rtde("127.0.0.1", 500.0, port=port, timeout_s=1.0)
    msg = str(info.value)
    assert msg.startswith(f"UR controller (RTDE) at 127.0.0.1:{port}: cannot connect (ConnectionRefusedError")
    assert "powered on" in msg and "firewall" in msg and "nothing was sent" in msg
    assert isinstance(info.value, CurlbotError)


def test_ur_rtdes_runtime_errors_become_robot_unreachable_errors():
    def refuse(host, frequency):
        raise RuntimeError(UR_RTDE_REFUSED)

    with _Listener() as lst:
        with pytest.raises(RobotUnreachableError, match=r"at 127.0.0.1:30004: ur_rtde's receive interface "
                                                        r"could not connect \(Error: Could not connect"):
            connect_rtde("127.0.0.1", 500.0, port=lst.port, make_receive=refuse, make_control=refuse)

        disconnected = []

        class Receive:
            def disconnect(self):
                disconnected.append(True)

        def no_control(host, frequency):
            raise RuntimeError("RTDE control script is not running!")

        with pytest.raises(RobotUnreachableError, match="Remote Control mode") as info:
            connect_rtde("127.0.0.1", 500.0, port=lst.port, make_receive=lambda h, f: Receive(),
                         make_control=no_control)
        assert "control interface could not start (RTDE control script is not running!)" in str(info.value)
        assert disconnected == [True]


def test_curl_dry_run_against_no_robot_prints_one_line_and_exits_2(capsys):
    if _port_open(RTDE_PORT):
        pytest.skip("a process (a URSim or a real controller tunnel) listens on 127.0.0.1:30004, so no refused connection can be provoked; the wrapping of ur_rtde's error is tested apart (test_ur_rtdes_runtime_errors_become_robot_unreachable_errors)")
    assert main(["curl", "--robot", "ur5", "--host", "127.0.0.1", "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert err[0].startswith("curlbot curl: error: UR controller (RTDE) at 127.0.0.1:30004: cannot connect")
    with pytest.raises(RobotUnreachableError):
        RtdeUR5(host="127.0.0.1")


def _robot(**state):
    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home, **state)
    return RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm))


def test_controller_limits_are_read_and_a_slowed_controller_refuses_a_fast_shot():
    lim = _robot().controller_limits()
    assert (lim.speed_slider, lim.speed_scaling, lim.safety_mode_name, lim.robot_mode_name) == \
        (1.0, 1.0, "NORMAL", "RUNNING")
    assert lim.problems() == []
    lim.check()
    slow = _robot(speed_slider=0.5, speed_scaling=0.5, safety_mode=2).controller_limits()
    with pytest.raises(SafetyError) as info:
        slow.check("the takeout shot")
    msg = str(info.value)
    assert msg.startswith("the takeout shot refused before moving: safety mode REDUCED (2), not NORMAL")
    assert "the speed slider is at 50 % (needs 100 %)" in msg
    assert _robot(speed_slider=0.3).controller_limits().problems(min_speed_fraction=0.25) == []
    stopped = _robot(safety_mode=3).controller_limits()
    assert "a protective stop is active" in stopped.problems()
