"""Camera calibration by the arm in the rendered cell, tool localisation over random placements,
grasping from the stand, and the faults of locating and grasping (seed 001 Sec. IV-A stage 1)."""

import numpy as np
import pybullet as p
import pytest

from app.commands.locate import locate_report
from perception.camera import CalibrationError, CameraCalibration, MarkerNotFound
from policies.locate import (VIEW_CLEAR_Q, GraspConfig, GraspError, calibrate_cell, calibration_report, grasp_tool,
                             locate_tool, nominal_intrinsics, place_tool)
from robots.sim.cell import SimCell, SimCellConfig, geometry_of, place_tool_in_world, random_placements, tool_truth


@pytest.fixture(scope="module")
def sim():
    """The simulated cell after `curlbot calibrate`'s procedure: 18 seeded board views rendered by PyBullet."""
    c = SimCell.build(SimCellConfig(seed=0))
    c.calibration = calibrate_cell(c)
    yield c
    c.close()


@pytest.fixture(scope="module")
def cell(sim):
    sim.robot.move_joints(np.array(VIEW_CLEAR_Q))
    return sim.world, sim.robot, sim.calibration


def _locate(world, cal, frames=1):
    return locate_tool(world.render, cal, geometry_of(world), frames=frames)


@pytest.mark.slow
def test_calibration_from_rendered_board_views_recovers_pybullet_intrinsics_and_camera_pose(cell):
    world, _, cal = cell
    rep = calibration_report(cal, world.camera_K, world.T_world_cam)
    # K from PyBullet's projection matrix (fy = 480 / (2 tan 20 deg) = 659.4 px) is the truth
    assert rep["focal_error_pct"] < 1.0
    assert rep["principal_point_error_px"] < 5.0
    assert rep["extrinsic_position_error_mm"] < 3.0
    assert rep["extrinsic_rotation_error_deg"] < 1.0
    assert rep["views_used"] >= 10 and rep["rms_px"] < 1.0


@pytest.mark.slow
def test_calibration_file_is_refused_when_the_camera_changed(sim, cell, tmp_path):
    world, _, cal = cell
    path = cal.save(tmp_path / "cam.json")
    again = CameraCalibration.load(path, expect=nominal_intrinsics(sim))
    assert np.allclose(again.T_base_cam, cal.T_base_cam)
    wider = nominal_intrinsics(sim)
    wider = type(wider)(K=wider.K * np.array([[0.8, 1, 1], [1, 0.8, 1], [1, 1, 1]]), dist=wider.dist,
                        width=wider.width, height=wider.height)
    with pytest.raises(CalibrationError, match="stale"):
        CameraCalibration.load(path, expect=wider)
    with pytest.raises(CalibrationError, match="curlbot calibrate"):
        CameraCalibration.load(tmp_path / "missing.json")


@pytest.mark.slow
def test_tool_found_within_3mm_and_2deg_at_20_random_placements_and_grasped_every_time(cell):
    world, robot, cal = cell
    cfg = GraspConfig(q_view_rad=VIEW_CLEAR_Q)
    errors = []
    for x, y, yaw in random_placements(20, seed=1):
        place_tool_in_world(world, x, y, yaw)
        est = _locate(world, cal)
        rep = locate_report(est, tool_truth(world))
        errors.append((rep["position_error_mm"], rep["orientation_error_deg"]))
        result = grasp_tool(robot, lambda: est, cfg)
        assert result.held == world.tool_id and result.attempts == 1
        # held: the arm backed up 8 cm and the tool came with it, off its stand (centre at 0.15 m)
        assert world.T_world_tool()[2, 3] > 0.15 + 0.07
        place_tool(robot, result.T_base_pad, cfg)
        assert robot.held is None
        back = world.T_world_tool()[:3, 3]
        assert np.linalg.norm(back[:2] - (x, y)) < 3e-3  # put back where it was found
    errors = np.array(errors)
    assert errors[:, 0].max() <= 3.0 and errors[:, 1].max() <= 2.0


def test_invisible_marker_is_a_clear_error_and_nothing_moves(cell):
    world, robot, cal = cell
    place_tool_in_world(world, 0.30, 0.0, 0.0)
    cover = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=(0.05, 0.05, 0.005),
                                                         physicsClientId=world.client),
                              basePosition=(0.30, 0.0, 0.25), physicsClientId=world.client)
    q0 = robot.joints()
    try:
        with pytest.raises(MarkerNotFound, match="marker 7 is not visible"):
            grasp_tool(robot, lambda: _locate(world, cal), GraspConfig(q_view_rad=VIEW_CLEAR_Q))
    finally:
        p.removeBody(cover, physicsClientId=world.client)
    assert np.abs(robot.joints() - q0).max() < 1e-3


def test_tipped_over_tool_is_an_implausible_pose(cell):
    world, robot, cal = cell
    place_tool_in_world(world, 0.30, 0.0, 0.0)
    pos = (0.30, 0.0, 0.15)
    p.resetBasePositionAndOrientation(world.tool_id, pos, p.getQuaternionFromEuler((0.6, 0, 0)),
                                      physicsClientId=world.client)
    with pytest.raises(MarkerNotFound, match="implausible"):
        _locate(world, cal)
    place_tool_in_world(world, 0.30, 0.0, 0.0)


@pytest.mark.slow
def test_a_missed_grasp_is_seen_from_the_gripper_and_retried_once(cell):
    world, robot, cal = cell
    place_tool_in_world(world, 0.30, 0.05, 0.3)
    calls = []

    def locate_then_someone_moves_it():
        est = _locate(world, cal)
        if not calls:  # after the first look, the tool is pushed 6 cm aside: the jaws close on air
            place_tool_in_world(world, 0.30, -0.01, 0.3)
        calls.append(est)
        return est

    result = grasp_tool(robot, locate_then_someone_moves_it, GraspConfig(q_view_rad=VIEW_CLEAR_Q))
    assert result.attempts == 2 and len(calls) == 2 and result.held == world.tool_id
    place_tool(robot, result.T_base_pad, GraspConfig(q_view_rad=VIEW_CLEAR_Q))

    stale = _locate(world, cal)
    place_tool_in_world(world, 0.36, 0.08, 0.0)  # gone from where the (stale) estimate says
    with pytest.raises(GraspError, match="2 attempts"):
        grasp_tool(robot, lambda: stale, GraspConfig(q_view_rad=VIEW_CLEAR_Q))
    assert robot.held is None


def test_locate_command_prints_estimate_truth_and_error(cell, tmp_path, capsys):
    import json

    from app.cli import main

    _, _, cal = cell
    path = cal.save(tmp_path / "cam.json")
    assert main(["locate", "--json", "--calibration", str(path), "--x", "0.35", "--y", "-0.05",
                 "--yaw", "30"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["truth"]["position_m"][:2] == pytest.approx([0.35, -0.05], abs=1e-4)
    assert out["position_error_mm"] < 3.0 and out["orientation_error_deg"] < 2.0
    assert out["estimate"]["position_m"] == pytest.approx(out["truth"]["position_m"], abs=3e-3)
    assert main(["locate", "--calibration", str(tmp_path / "none.json")]) == 2
    assert "curlbot calibrate" in capsys.readouterr().err


def test_grasp_on_rtde_ur5_judges_the_gripper_with_the_given_check():
    from policies.locate import ToolEstimate
    from robots.kinematics import Kinematics
    from robots.model import load_ur5
    from robots.rtde_ur5 import RtdeUR5

    try:
        from fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR
    except ImportError:  # tests/ made a package
        from tests.robots.fake_rtde import FakeControl, FakeGripper, FakeReceive, FakeUR

    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home)
    gripper = FakeGripper(arm)
    robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm), gripper=gripper)
    T_pad = np.eye(4)
    T_pad[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_pad[:3, 3] = (0.30, 0.0, 0.10)
    est = ToolEstimate(T_pad, T_pad, T_pad, 1, "plane")
    result = grasp_tool(robot, lambda: est, holding=lambda state: True)
    assert result.attempts == 1 and [e[0] for e in gripper.events] == ["open", "close"]
    assert robot.tcp_pose()[2, 3] == pytest.approx(0.10 + 0.08, abs=1e-4)  # lifted off the stand
    # this gripper reports nothing: without a real check every grasp counts as missed
    with pytest.raises(GraspError, match="2 attempts"):
        grasp_tool(robot, lambda: est)
    # a gripper that reports its object detection is judged by that report
    reporting = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm),
                        gripper=FakeGripper(arm, holds=True))
    assert grasp_tool(reporting, lambda: est).attempts == 1
