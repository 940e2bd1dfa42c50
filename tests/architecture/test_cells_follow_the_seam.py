"""Both cells implement `robots.cell.Cell`, and what their streams carry names no material."""

import numpy as np

from robots.cell import Cell, ForceProbe, SensorStreams, StreamCapture
from robots.real.cell import RealCell
from robots.sim.cell import SimCell, SimCellConfig


def test_the_simulated_and_the_real_cell_have_every_member_of_the_protocol():
    for cls in (SimCell, RealCell):
        missing = [m for m in ("fixed_camera", "tool_geometry", "view_clear_q", "swipe_site", "swipe_settings", "patch", "capture",
                               "mount_force_probe", "sheet", "arm_limits", "shoot", "truth", "close")
                   if not callable(getattr(cls, m, None))]
        assert missing == [], (cls.__name__, missing)


def test_a_simulated_swipe_crosses_the_seam_as_streams_without_truth():
    with SimCell.build(SimCellConfig(surface="pvc_board", seed=0)) as cell:
        assert isinstance(cell, Cell)
        cell.robot.pick_tool()          # the tool in the jaws (the simulator's pick: this test is about streams)
        with cell.capture(("friction", "normal"), seed=1) as cap:
            assert isinstance(cap, StreamCapture)
            log = cell.robot.swipe(_start(cell), (1.0, 0.0, 0.0), 0.1, 0.25, 1.2, force_n=1.0)
        out = cap.streams(log)
        assert isinstance(out, SensorStreams) and set(out.streams) == {"friction", "normal"}
        assert out.streams["normal"].rate_hz == 100.0 and out.streams["normal"].unit == "N"
        assert out.contact and np.median(out.streams["normal"].samples[out.streams["normal"].samples > 0.5]) > 0.5
        text = repr(sorted(out.meta.items()))
        assert "pvc" not in text and "polymers" not in text and not hasattr(out, "truth")
        assert cell.truth()["surface"]["name"] == "pvc_board"          # the one door, for reports


def test_the_simulated_force_probe_is_a_force_probe():
    with SimCell.build(SimCellConfig(surface="pvc_board", seed=0)) as cell:
        assert isinstance(cell.mount_force_probe(), ForceProbe)


def _start(cell):
    site = cell.swipe_site()
    T = np.eye(4)
    T[:3, :3] = site.R_tool_down
    T[:3, 3] = (*site.start_xy_m, site.surface_z_m + 0.01)
    return T
