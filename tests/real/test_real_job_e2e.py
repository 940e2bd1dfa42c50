"""`curlbot curl --robot ur5` end to end against fakes of every device at once (tests/real/cell_fakes.py:
the fake ur_rtde control/receive interfaces in real time, the local XELA websocket server, fake
PortAudio, the fake Robotiq URCap socket, image files as the two cameras).

The fixed camera's image is rendered by the simulator with the arm out of view, so the tool's
marker is where the real camera would see it, and its calibration is the simulated camera's
truth; the lane camera's image is rendered with blocks a and b at rest at known places, beside the
surveyed fiducials of the cell file. The classifier is a stand-in trained on "real" recordings
(the shipped one, a simulated signal model, is refused on a real cell by design).

Checked: the stages run in order on the RealCell and the motions reach the controller in that
order (view pose, tool grasp, descent, force-held haptic swipe, sound swipe, put back, block
grasp, the servoJ shot, clear view); nothing moves without --yes; an injected controller error
and a Ctrl-C in the shot stop the arm (speedStop, stopScript; the arm not left moving); every
finished swipe is in the HDF5 dataset, also after the failure.
"""

import argparse
import io

import numpy as np
import pytest

from reasoning.errors import CurlbotError

from cell_fakes import A_XY, MOTION_CALLS, render_images, rendered_cell



@pytest.fixture(scope="module")
def rendered():
    return render_images()


class RealClassifier:
    """A classifier trained on recordings of a real cell (its provenance says so): uniform-ish."""

    modalities = ("sound", "friction", "normal")
    classes = ["wood", "polymers", "metals"]
    info = {"provenance": {"signal_model": "real", "fit": [], "validation": []}}

    def __init__(self):
        self.seen = []

    def predict_proba(self, recordings):
        self.seen.extend(recordings)
        return np.array([[0.7, 0.2, 0.1]] * len(recordings))


def _args(cell, **kw):
    base = dict(shot="raise", cell=str(cell), host=None, camera=None, dry_run=False, yes=True,
                reduced_speed=False, material=None, materials=None, target_distance=0.2, seed=0,
                min_confidence=0.6, classifier=None, analytic=True, friction="class", no_probe=True)
    base.update(kw)
    return argparse.Namespace(**base)


def _run(fk, tmp_path, **kw):
    from app.commands.real_job import run_real

    out = tmp_path / "recordings.h5"
    clf = kw.pop("clf", RealClassifier())
    stdin = kw.pop("stdin", None)
    make = kw.pop("make_robot", fk.make_robot)
    rc = run_real(_args(fk.path, **kw), make_robot=make, stdin=stdin, classifier=clf,
                  cell_options={"sound_backend": fk.sound, "out": out})
    return rc, out, clf


def _cell(tmp_path, rendered, **kw):
    return rendered_cell(tmp_path, **kw)


def _motions(arm):
    return [n for n in arm.names() if n in MOTION_CALLS]


@pytest.mark.slow
def test_the_real_job_runs_every_stage_on_the_fakes_and_saves_the_swipe(tmp_path, rendered, capsys):
    from perception.dataset import read_dataset

    with _cell(tmp_path, rendered) as fk:
        rc, out, clf = _run(fk, tmp_path)
        arm, gripper = fk.arm, fk.gripper.state.commands
    assert rc == 0
    printed = capsys.readouterr()
    assert "commands pass their checks; nothing was moved" in printed.out      # the dry run first
    for stage in ("cell", "locate+grasp", "swipe", "classify", "put back", "physics", "shot"):
        assert f"stage: {stage}" in printed.err, stage
    # the motions in order: view pose, approach and grasp the tool, descent (speedL until contact),
    # the force-held haptic swipe, the sound swipe, put back, grasp a, the shot (servoJ), clear view
    names = arm.names()
    first = {n: names.index(n) for n in ("moveJ", "forceMode", "forceModeStop", "servoJ")}
    assert names[[i for i, n in enumerate(names) if n in MOTION_CALLS][0]] == "moveJ"
    assert np.allclose(arm.calls[first["moveJ"]][1][0], [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0],
                       atol=1e-6)                                                    # out of the camera's view
    assert first["moveJ"] < first["forceMode"] < first["forceModeStop"] < first["servoJ"]
    after_force = names[first["forceModeStop"]:first["servoJ"]]
    assert after_force.count("speedL") > 50                              # the sound swipe (no force mode)
    assert "moveL" in names[first["servoJ"]:]                           # clear view after the shot
    tail = names[max(i for i, n in enumerate(names) if n in MOTION_CALLS) + 1:]
    assert "speedStop" in tail and "stopScript" in tail                  # the cell closed: arm stopped
    assert names.count("forceMode") == 1 and names.count("servoStop") == 1
    assert sum(1 for g in gripper if g.startswith("SET POS 255")) == 2      # closed on the tool, then on a
    # the recording: one swipe (haptic + sound) in the dataset, labelled as a real one
    recs = read_dataset(out).recordings
    assert len(recs) == 1 and len(clf.seen) == 1
    r = recs[0]
    assert set(r.signals) == {"sound", "friction", "normal"} and r.contact and r.source == "ur5-real"
    assert r.extra["signal_model"] == "real" and r.extra["errors"] == {}
    assert r.signals["sound"].rate_hz == 44100.0 and r.signals["normal"].rate_hz == 200.0
    # the outcome: the lane camera's image measured where the blocks rest
    assert f"outcome (lane camera): a at {A_XY[0]:.2f}" in printed.out


@pytest.mark.slow
def test_nothing_moves_and_no_device_opens_without_confirmation(tmp_path, rendered):
    with _cell(tmp_path, rendered) as fk:
        with pytest.raises(CurlbotError, match="not confirmed \\(answer 'n'\\); nothing was moved"):
            _run(fk, tmp_path, yes=False, stdin=io.StringIO("n\n"))
        assert not set(fk.arm.names()) & MOTION_CALLS
        assert fk.gripper.state.commands == [] and fk.xela.connections == 0   # not even activated


@pytest.mark.slow
def test_what_would_fail_after_moving_is_refused_before(tmp_path, rendered):
    """The shipped classifier (a simulated signal model), the simulated friction map (the probe,
    --friction fused) and the controller's slider are refused before the first motion."""
    with _cell(tmp_path, rendered) as fk:
        with pytest.raises(CurlbotError, match=r"trained on signal model \d.*curlbot record --robot ur5.*"
                                               r"refused before anything moved"):
            _run(fk, tmp_path, clf=None)
        with pytest.raises(CurlbotError, match=r"fitted on signal model \d.*refused before anything moved"):
            _run(fk, tmp_path, friction="fused")
        fk.speed_slider = 0.3
        with pytest.raises(CurlbotError, match=r"the job \(its shot\) refused before moving: the speed slider is at 30 %"):
            _run(fk, tmp_path)
        assert all(not set(a.names()) & MOTION_CALLS for a in fk.arms)
        assert fk.gripper.state.commands == []


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["error", "ctrl-c"])
def test_a_fault_in_the_shot_stops_the_arm_and_keeps_the_recording(tmp_path, rendered, fault):
    from perception.dataset import read_dataset

    with _cell(tmp_path, rendered) as fk:
        if fault == "error":
            fk.fail_on = {"servoJ": 10}
            match = r"stage 'shot' failed: scripted failure on servoJ call #10.*arm was stopped; 1 recording\(s\) kept"
        else:
            fk.interrupt_on = {"servoJ": 10}
            match = r"interrupted \(Ctrl-C\): the arm was stopped; 1 recording\(s\) kept"
        with pytest.raises(CurlbotError, match=match):
            _run(fk, tmp_path)
        arm = fk.arm
    names = arm.names()
    k = max(i for i, n in enumerate(names) if n == "servoJ")
    assert "speedStop" in names[k:] and "stopScript" in names[k:]
    assert not set(names[k + 1:]) & MOTION_CALLS                 # nothing moved after the fault
    assert np.allclose(arm.velocity_ub, 0.0)                     # not left moving
    assert len(read_dataset(tmp_path / "recordings.h5").recordings) == 1


@pytest.mark.slow
def test_the_job_swipes_with_the_cell_files_swipe_settings(tmp_path, rendered):
    """The job's swipes take the cell file's `[swipe]` speed and force limit (issue 26 item 3):
    edited away from the defaults (0.25 m/s, 10 N), the commanded swipe speed, the arm's peak
    speedL during the force-held pass and its force guard during the swipe follow the file."""
    seen = []
    with _cell(tmp_path, rendered, swipe="swipe_speed_mps = 0.2\nforce_limit_n = 7.0") as fk:
        def make(host, ur5, speed_fraction=1.0):
            robot = fk.make_robot(host, ur5, speed_fraction)
            inner = robot.swipe

            def spy(T_start, direction, distance_m, speed_mps, accel_mps2, force_n=None):
                seen.append((speed_mps, robot.limits.force_max_n, force_n))
                return inner(T_start, direction, distance_m, speed_mps, accel_mps2, force_n)

            robot.swipe = spy
            return robot

        from app.commands.real_job import run_real

        rc = run_real(_args(fk.path), make_robot=make, classifier=RealClassifier(),
                      cell_options={"sound_backend": fk.sound, "out": tmp_path / "r.h5"})
        arm = fk.arm
    assert rc == 0
    assert [(s, f) for s, f, _ in seen] == [(0.2, 7.0), (0.2, 7.0)]        # haptic and sound pass
    assert arm is not None and seen[0][2] == pytest.approx(1.0)            # pressed at the threshold
    names = arm.names()
    k0, k1 = names.index("forceMode"), names.index("forceModeStop")
    peak = max(np.linalg.norm(arm.calls[i][1][0][:3]) for i in range(k0, k1) if names[i] == "speedL")
    assert peak == pytest.approx(0.2, abs=1e-9)


class CommandLog:
    """The connected arm, its `Robot` commands logged as (what, where the TCP ended) once they ran."""

    KINDS = ("move_joints", "move_linear", "move_until_contact", "swipe", "follow", "timed_release",
             "gripper_open", "gripper_close")

    def __init__(self, robot, log: list):
        object.__setattr__(self, "_robot", robot)
        object.__setattr__(self, "_log", log)

    def __getattr__(self, name):
        attr = getattr(self._robot, name)
        if name not in self.KINDS:
            return attr

        def logged(*a, **kw):
            out = attr(*a, **kw)
            self._log.append((name, self._robot.tcp_pose()[:3, 3].copy()))
            return out
        return logged

    def __setattr__(self, name, value):
        setattr(self._robot, name, value)


@pytest.mark.slow
def test_the_dry_run_is_the_job_the_arm_runs(tmp_path, rendered):
    """The job on the fake arm and the same job on the checking robot (`app.dry_run`, the same
    stand-in classifier) give the same command sequence, ending at the same places within the
    nominal values' error (the tool located by camera vs on its stand, the contact found by the
    fake's force vs the surveyed height): within 5 mm."""
    from app.dry_run import _curl_job, dry_run
    from robots.real.cell import load_real_cell

    ran: list = []
    with _cell(tmp_path, rendered) as fk:
        rc, _, _ = _run(fk, tmp_path, make_robot=lambda h, u, f=1.0: CommandLog(fk.make_robot(h, u, f), ran))
        args = _args(fk.path)
        cfg = load_real_cell(fk.path)
        checked = dry_run(args, cfg, fk.make_robot(cfg.host, _ur5(cfg)), job=_curl_job(args, RealClassifier()),
                          print_=lambda line: None)
    assert rc == 0
    kinds = [c.kind for c in checked]
    assert [k for k, _ in ran] == kinds
    assert kinds.count("swipe") == 2 and kinds.count("timed_release") == 1
    # where each motion ended (the gripper's commands are left out: the fake controller records
    # setTcp without applying it to the pose it reports, so the first one under the jaw TCP reads
    # the tool's TCP there)
    gaps = [float(np.linalg.norm(p - np.asarray(c.tcp_m))) for (k, p), c in zip(ran, checked)
            if not k.startswith("gripper")]
    kinds = [k for k in kinds if not k.startswith("gripper")]
    assert max(gaps) < 0.005, " ".join(f"{k}:{g:.4f}" for k, g in zip(kinds, gaps))


def _ur5(cfg):
    from robots.model import UR5Config

    T = np.eye(4)
    T[:3, 3] = cfg.tcp_offset_m
    return UR5Config(tcp_offset=T)
