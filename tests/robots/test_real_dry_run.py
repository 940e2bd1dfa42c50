"""`curlbot curl --robot ur5 --dry-run` against the fake ur_rtde: it reads the arm's state,
checks every planned motion and sends no motion command; a bad cell file is refused clearly."""

import argparse

import numpy as np
import pytest

from app.commands.real_job import run_real
from policies.real import load_real_cell
from reasoning.errors import ConfigError, CurlbotError
from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.rtde_ur5 import RtdeUR5

try:
    from fake_rtde import FakeControl, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeReceive, FakeUR

MOTION_CALLS = {"moveL", "moveJ", "speedL", "speedJ", "servoJ", "servoL", "forceMode", "moveUntilContact"}


def _args(**kw):
    base = dict(shot="raise", cell=None, host=None, camera=None, dry_run=True, materials=None,
                target_distance=0.2, yes=False, reduced_speed=False, material=None, seed=0,
                min_confidence=0.6, classifier=None)
    base.update(kw)
    return argparse.Namespace(**base)


def _fake_factory(made):
    def make(host, ur5):
        model = load_ur5(ur5)
        arm = FakeUR(Kinematics(model), model.q_home)
        made.append(arm)
        return RtdeUR5(host=host, ur5=ur5, control=FakeControl(arm), receive=FakeReceive(arm))
    return make


@pytest.mark.slow
def test_dry_run_checks_every_motion_and_moves_nothing(capsys):
    made = []
    assert run_real(_args(), make_robot=_fake_factory(made)) == 0
    out = capsys.readouterr().out
    assert "connected to 192.168.1.10" in out and "all 16 motions pass their checks" in out
    assert "haptic swipe (force held)" in out and "shot: accelerate along the lane" in out
    sent = {c[0] for c in made[0].calls}
    assert not sent & MOTION_CALLS, sent & MOTION_CALLS


def test_dry_run_refuses_an_unreachable_swipe_and_names_the_motion(tmp_path, capsys):
    cell = tmp_path / "cell.toml"
    cell.write_text('[swipe]\nswipe_start_xy_m = [1.2, -0.37]\n')
    made = []
    with pytest.raises(CurlbotError, match="motion 'above the swipe start' would be refused"):
        run_real(_args(cell=str(cell)), make_robot=_fake_factory(made))
    assert "REFUSED" in capsys.readouterr().out
    assert not {c[0] for c in made[0].calls} & MOTION_CALLS


@pytest.mark.slow
def test_without_dry_run_the_plan_is_printed_and_nothing_moves_unconfirmed(capsys, monkeypatch):
    import io

    import app.commands.real_job as job

    monkeypatch.setattr(job, "preflight", lambda args, cfg, clf=None, robot=None: clf)   # tests/real check it

    for answer in ("", "no\n"):
        made = []
        with pytest.raises(CurlbotError, match="not confirmed .*nothing was moved. Pass --yes"):
            run_real(_args(dry_run=False), make_robot=_fake_factory(made), stdin=io.StringIO(answer))
        assert "all 16 motions pass their checks" in capsys.readouterr().out
        assert not {c[0] for c in made[0].calls} & MOTION_CALLS
        assert made[0].calls[-1][0] == "speedStop"        # stopped all the same


def test_reduced_speed_lists_capped_speeds_and_refuses_the_shot(capsys):
    made = []
    assert run_real(_args(reduced_speed=True), make_robot=_fake_factory(made)) == 0
    out = capsys.readouterr().out
    assert "reduced-speed mode: every motion at 10 %" in out
    assert "2. above the tool stand [line, tool TCP] -> [0.3, 0.0, 0.18] m at 0.025" in out
    assert "REFUSED: reduced-speed mode (10 %): shots are refused" in out
    assert "15 motions pass their checks, the shot is refused in reduced-speed mode" in out


def test_cell_file_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[swipe]\nswipe_sped_mps = 0.25\n')
    with pytest.raises(ConfigError, match=r"unknown keys \['swipe_sped_mps'\]"):
        load_real_cell(bad)
    bad.write_text('[swipe]\ncontact_threshold_n = 20.0\n')
    with pytest.raises(ConfigError, match="contact_threshold_n 20.0 N must be below force_limit_n 10.0 N"):
        load_real_cell(bad)
    with pytest.raises(ConfigError, match="no real-cell file"):
        load_real_cell(tmp_path / "missing.toml")
    assert np.allclose(load_real_cell().tcp_offset_m, (0, 0, 0.14))
