"""`curlbot record --robot ur5 --label NAME[:CATEGORY]` on fakes of every device: the swipes of a
surface outside the catalog land in the same HDF5 format, labelled, one appended per swipe; no
motion without confirmation; a fault keeps the finished swipes."""

import argparse
import io

import pytest

from reasoning.errors import ConfigError, CurlbotError

from cell_fakes import MOTION_CALLS, rendered_cell


def _args(cell, out, **kw):
    base = dict(robot="ur5", cell=str(cell), host=None, camera=None, label="cork_board:wood", surface=None,
                swipes=2, out=str(out), calibration=None, calibrate=False, threshold_counts=39000.0,
                threshold_n=None, seed=0, no_progress=True, json=False, dry_run=False, yes=True,
                reduced_speed=False)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.slow
def test_real_swipes_of_a_labelled_surface_are_appended_to_the_dataset(tmp_path, capsys):
    from app.commands.record import _run_real
    from perception.dataset import read_dataset

    out = tmp_path / "cork.h5"
    with rendered_cell(tmp_path) as fk:
        assert _run_real(_args(fk.path, out), make_robot=fk.make_robot,
                         cell_options={"sound_backend": fk.sound}) == 0
        names = fk.arm.names()
    printed = capsys.readouterr().out
    assert "commands pass their checks; nothing was moved" in printed       # the session, dry run first
    assert printed.count("pressed at 1.00 N") == 2 and "timed_release" not in printed   # 2 swipes, no shot
    recs = read_dataset(out).recordings
    assert len(recs) == 2
    for r in recs:
        assert (r.surface, r.category, r.source, r.tool) == ("cork_board", "wood", "ur_rtde", "xela-sound")
        assert set(r.signals) == {"sound", "friction", "normal"} and r.contact
        assert r.extra["signal_model"] == "real" and r.extra["reduced_speed"] is False
    assert names.count("forceMode") == 2 and "servoJ" not in names          # two haptic swipes, no shot
    assert names[-2:] == ["speedStop", "stopScript"]


@pytest.mark.slow
def test_record_refuses_without_confirmation_or_label(tmp_path):
    from app.commands.record import _run_real, parse_label

    with rendered_cell(tmp_path) as fk:
        with pytest.raises(CurlbotError, match="not confirmed"):
            _run_real(_args(fk.path, tmp_path / "x.h5", yes=False), make_robot=fk.make_robot,
                      stdin=io.StringIO(""))
        assert not set(fk.arm.names()) & MOTION_CALLS
        with pytest.raises(CurlbotError, match="needs --label NAME"):
            _run_real(_args(fk.path, tmp_path / "x.h5", label=None), make_robot=fk.make_robot)
    assert parse_label("felt") == ("felt", None)
    with pytest.raises(ConfigError, match="expected NAME or NAME:CATEGORY"):
        parse_label("felt:")


@pytest.mark.slow
def test_a_fault_in_the_second_swipe_stops_the_arm_and_keeps_the_first(tmp_path):
    from app.commands.record import _run_real
    from perception.dataset import read_dataset

    out = tmp_path / "cork.h5"
    with rendered_cell(tmp_path) as fk:
        fk.fail_on = {"forceMode": 2}
        with pytest.raises(CurlbotError, match=r"scripted failure on forceMode call #2.*1 recording\(s\) kept"):
            _run_real(_args(fk.path, out), make_robot=fk.make_robot, cell_options={"sound_backend": fk.sound})
        names = fk.arm.names()
    k = names.index("forceMode", names.index("forceMode") + 1)
    assert "speedStop" in names[k:] and names[-1] == "stopScript" and not set(names[k + 1:]) & MOTION_CALLS
    assert len(read_dataset(out).recordings) == 1
