"""`curlbot calibrate --robot ur5`: the ChArUco routine on a real cell asks before the arm moves
and writes the cell file's calibration store (tests/real/cell_fakes.py: fakes of every device)."""

import argparse
import io

import pytest

from app.commands.calibrate import _run_real
from reasoning.errors import CurlbotError

from cell_fakes import MOTION_CALLS, fake_cell


def _args(cell, **kw):
    base = dict(robot="ur5", cell=str(cell), host=None, camera=None, reduced_speed=False, yes=False,
                views=6, seed=0, json=True, out=None)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.slow
def test_the_real_calibration_moves_nothing_without_confirmation(tmp_path):
    with fake_cell(tmp_path) as fk:
        with pytest.raises(CurlbotError, match="not confirmed.*nothing was moved"):
            _run_real(_args(fk.path), make_robot=fk.make_robot, stdin=io.StringIO("n\n"))
        assert all(not set(a.names()) & MOTION_CALLS for a in fk.arms)
        assert fk.arms                                  # it did connect and read the arm first
