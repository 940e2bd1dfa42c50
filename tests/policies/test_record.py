"""The recording procedure (seed 001 Sec. IV-A stages 2-3, Appendix A) on the simulated arm and on
RtdeUR5 against the fake ur_rtde: commanded vs measured swipe, the surface's signals, each fault."""

import json

import numpy as np
import pybullet as p
import pytest

from app.cli import main
from policies.locate import grasp_in_cell, nominal_intrinsics
from perception.camera import CameraCalibration
from perception.dataset import read_dataset
from app.simdata.swipes import generate
from policies.record import (
    ForceOvershoot,
    NoContactError,
    RecordConfig,
    SwipeUnreachable,
    record_session,
    record_swipe,
    swipe_passes,
)
from reasoning.errors import ConfigError
from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.cell import SwipeSite
from robots.rtde_ur5 import RtdeUR5
from robots.sim.cell import SimCell, SimCellConfig, sim_site
from robots.sim.surfaces import get_surface

try:
    from fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR

SURFACE = "particleboard"  # catalog: mu 0.42, 8e4 N/m


def _truth_calibration(cell):
    """The camera's true K and pose (the calibration itself is tested in test_locate.py)."""
    return CameraCalibration(intrinsics=nominal_intrinsics(cell), T_base_cam=cell.world.T_world_cam)


@pytest.fixture(scope="module")
def held():
    """The arm holding the tool it located by camera and grasped from its stand, over SURFACE."""
    cell = SimCell.build(SimCellConfig(surface=SURFACE, seed=0))
    cell.calibration = _truth_calibration(cell)
    grasp = grasp_in_cell(cell)
    assert grasp.held == cell.world.tool_id
    yield cell
    cell.close()


def test_threshold_is_39000_counts_through_the_xela_calibration_or_given_in_newtons():
    assert RecordConfig().contact_threshold_n == pytest.approx(1.0)  # (39000 - 38000) / 1000 counts/N
    assert RecordConfig(threshold_counts=41000).contact_threshold_n == pytest.approx(3.0)
    assert RecordConfig(threshold_n=2.5, threshold_counts=41000).contact_threshold_n == 2.5
    with pytest.raises(ConfigError, match="37000"):
        RecordConfig(threshold_counts=37000).validated()
    with pytest.raises(ConfigError, match="safety limit"):
        RecordConfig(threshold_n=12.0, force_limit_n=10.0).validated()


@pytest.mark.slow
def test_recorded_swipe_has_the_commanded_speed_and_force_and_the_surface_friction(held, tmp_path):
    cell = held
    surface = get_surface(SURFACE)
    site = sim_site(cell.world, cell.robot)
    rec, rep = record_swipe(cell, site, 3, surface=surface.name, category=surface.category)
    # Appendix A: 0.25 m/s, held at the 39,000-count threshold (1 N)
    assert rep.speed_mps == pytest.approx(0.25, rel=0.05)
    assert rep.normal_force_n == pytest.approx(1.0, rel=0.10)
    # PyBullet's measured friction over normal is the PAD's mu on the patch (its own pairing,
    # signal model 2), not the curling block's ...
    pad_mu = surface.pad_mu_ratio * surface.mu_kinetic
    assert rep.friction_ratio == pytest.approx(pad_mu, rel=0.05)
    assert abs(rep.friction_ratio - surface.mu_kinetic) > 0.2 * surface.mu_kinetic
    # ... and the descent stopped on the patch top (z = 10 mm) within 1 mm
    assert rep.contact_z_m == pytest.approx(cell.world.patch_top_z_m, abs=1e-3)
    # the sound pass stopped at that height: it touches with about the same force
    assert 0.5 < rep.sound_normal_force_n < 2.0
    # the recording: four modalities at their rates, the XELA signals of this surface
    assert {m: s.rate_hz for m, s in rec.signals.items()} == {"sound": 44100.0, "accel": 10000.0,
                                                              "friction": 100.0, "normal": 100.0}
    assert rec.surface == SURFACE and rec.contact and rec.source == "sim-ur5"
    normal, friction = rec.signals["normal"].data, rec.signals["friction"].data
    sliding = normal > 0.5
    assert np.median(normal[sliding]) == pytest.approx(1.0, rel=0.10)
    # the XELA's ratio: the pad's mu through this swipe's calibration error (5 % gain per axis)
    assert np.median(friction[sliding] / normal[sliding]) == pytest.approx(pad_mu, rel=0.2)
    assert rec.extra["xela_normal_counts_max"] > 39000
    assert np.std(rec.signals["sound"].data) > 0
    # and it goes into the dataset format
    out = record_session([surface], 1, tmp_path / "d.h5", lambda s, i, seed: rec, progress=False)
    ds = read_dataset(tmp_path / "d.h5")
    assert len(ds) == 1 and ds.recordings[0].surface == SURFACE and len(out) == 1


def test_no_contact_within_the_expected_depth_stops_retracts_and_says_so(held):
    cell = held
    site = sim_site(cell.world, cell.robot)
    wrong = SwipeSite(site.start_xy_m, site.surface_z_m + 0.05, site.direction, site.R_tool_down)
    with pytest.raises(NoContactError, match="no contact within 0.030 m"):
        swipe_passes(cell.robot, wrong)
    T = cell.robot.tcp_pose()
    assert T[2, 3] > wrong.surface_z_m - 0.02 + 0.04  # retracted 5 cm from the lowest point
    assert cell.robot.held == cell.world.tool_id


@pytest.mark.slow
def test_force_overshoot_stops_at_once_and_retracts(held):
    cell = held
    site = sim_site(cell.world, cell.robot)
    c = cell.world.client
    # a rigid bump 2 cm high across the haptic track, 10 cm along it: the pad runs into it
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=(0.01, 0.05, 0.01), physicsClientId=c)
    bump = p.createMultiBody(0, col, -1, basePosition=(site.start_xy_m[0] + 0.10, site.start_xy_m[1],
                                                       cell.world.patch_top_z_m + 0.01), physicsClientId=c)
    try:
        with pytest.raises(ForceOvershoot, match="safety limit 10.0 N"):
            swipe_passes(cell.robot, site)
        T = cell.robot.tcp_pose()
        assert T[0, 3] < site.start_xy_m[0] + 0.10  # stopped before passing the bump
        assert T[2, 3] > cell.world.patch_top_z_m + 0.04  # and lifted clear
        assert cell.robot.limits.force_max_n == 30.0  # the robot's own limit restored
    finally:
        p.removeBody(bump, physicsClientId=c)


def test_unreachable_swipe_is_refused_before_anything_moves(held):
    cell = held
    site = sim_site(cell.world, cell.robot)
    far = SwipeSite((1.05, -0.35), site.surface_z_m, site.direction, site.R_tool_down)
    q0 = cell.robot.joints()
    with pytest.raises(SwipeUnreachable, match="nothing moved"):
        swipe_passes(cell.robot, far)
    assert np.abs(cell.robot.joints() - q0).max() < 1e-6


def test_interrupted_session_keeps_every_finished_swipe(tmp_path):
    recs = generate(["particleboard", "cork_board"], 2, seed=0, progress=False)
    made = []

    def one(surface, i, seed):
        if len(made) == 3:
            raise KeyboardInterrupt
        made.append(recs[len(made)])
        return made[-1]

    swapped = []
    with pytest.raises(KeyboardInterrupt):
        record_session(["particleboard", "cork_board"], 2, tmp_path / "d.h5", one,
                       before_surface=swapped.append, progress=False)
    ds = read_dataset(tmp_path / "d.h5")
    assert len(ds) == 3 and [r.surface for r in ds.recordings] == [r.surface for r in made]
    assert swapped == ["particleboard", "cork_board"]


@pytest.mark.slow
def test_the_same_swipe_policy_drives_rtde_ur5_with_the_expected_calls():
    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home, surface_z_m=0.05, mu=0.4)
    robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm), gripper=FakeGripper(arm))
    R = robot.kin.fk(model.q_home)[:3, :3]
    site = SwipeSite((0.40, -0.2), 0.05, (1.0, 0.0, 0.0), R)
    rep = swipe_passes(robot, site, RecordConfig())
    names = arm.names()
    # above the start (moveJ), descent by speedL until the 1 N threshold, then the two swipes
    first = names.index("moveJ")
    assert "speedL" in names[first:names.index("forceMode")]
    assert names.count("forceMode") == 1 and names.count("forceModeStop") == 1  # haptic pass only
    _, (_, selection, wrench, _, _) = arm.calls[names.index("forceMode")]
    assert selection == [0, 0, 1, 0, 0, 0] and wrench == [0, 0, pytest.approx(1.0), 0, 0, 0]
    after = names[names.index("forceModeStop"):]
    assert after.count("speedL") > 500  # the sound pass: position-held speedL at the RTDE rate
    assert rep.speed_mps == pytest.approx(0.25, rel=0.05)
    assert rep.normal_force_n == pytest.approx(1.0, rel=0.10)
    assert rep.friction_ratio == pytest.approx(0.4, rel=0.05)
    assert rep.contact_z_m == pytest.approx(0.05, abs=1e-3)


@pytest.mark.slow
def test_record_command_writes_a_dataset_with_one_recording_per_swipe(tmp_path, capsys):
    with SimCell.build(SimCellConfig(seed=0)) as c:
        cal = _truth_calibration(c).save(tmp_path / "cam.json")
    out = tmp_path / "rec.h5"
    code = main(["record", "--surface", "cork_board", "--swipes", "1", "--out", str(out),
                 "--calibration", str(cal), "--no-progress", "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["recordings"] == 1 and summary["grasp_attempts"] == 1
    ds = read_dataset(out)
    assert len(ds) == 1 and ds.recordings[0].surface == "cork_board"
    assert ds.recordings[0].speed_mps == pytest.approx(0.25, rel=0.05)


def test_record_command_refuses_without_a_calibration(tmp_path, capsys):
    code = main(["record", "--surface", "cork_board", "--out", str(tmp_path / "x.h5"),
                 "--calibration", str(tmp_path / "none.json"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "curlbot calibrate" in err and "none.json" in err     # says where it looked
    assert not (tmp_path / "x.h5").exists()
