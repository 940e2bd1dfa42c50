"""No decision reads the simulator's truth (issue 14, item 3).

The surface-aware slide task and the main-job pipeline are run twice: once plainly, once with a
spy between them and the simulator. The spy gives the task a WRONG true friction and hands the
right one to the simulator only; after each real shot it also replaces every simulator-state
field of the `ShotOutcome` (stops, release state, error, success, mu) with wrong values, leaving
only what the cell observed (`ShotObservation`: the release as the robot knows it, the stops by
the lane camera). Whatever the task decides (release speeds, beliefs, predictions) must come
out bit for bit the same, while the report shows the spy's truth. A task that learned from the
simulator's stop or block speed, or planned with its true mu, would decide differently.

Refinement rollouts (a simulator used as a model, on the BELIEVED friction) pass the spy
untouched: they are a legitimate model, also on a real cell.
"""

import dataclasses

import pytest

import policies.curling as curling
from policies.curling import ShotOutcome, arm_limits_for, sheet_for_world, surface_aware_slides
from reasoning.decision import mixture_belief

SHEET = sheet_for_world()
LIMITS = arm_limits_for()
MU = 0.30           # the lane the simulator runs
WRONG_MU = 0.55     # the truth the task (and its report) is told
KEPT = {"shot", "mode", "plan", "observation"}   # what is not the simulator's state


def _falsified(out: ShotOutcome) -> ShotOutcome:
    """`out` with every simulator-state field wrong (an unknown new field fails loudly)."""
    wrong = {}
    for f in dataclasses.fields(out):
        if f.name in KEPT:
            continue
        value = getattr(out, f.name)
        if f.name == "mu_true":
            wrong[f.name] = WRONG_MU
        elif f.name == "track":
            wrong[f.name] = value[:0]
        elif isinstance(value, bool):
            wrong[f.name] = not value
        elif isinstance(value, float):
            wrong[f.name] = value + 0.05 if f.name != "release_v_mps" else value * 1.2
        else:
            raise AssertionError(f"ShotOutcome.{f.name} is new: say whether it is observed or truth")
    return dataclasses.replace(out, **wrong)


def _spy_executor(monkeypatch, calls: list, true_mu: float) -> None:
    """Between the task and the simulator: the wrong mu becomes `true_mu`, the outcome's truth
    becomes wrong. Calls with any other mu (rollouts on a belief) pass unchanged."""
    real = curling.execute_shot

    def spy(plan, mu_true, *args, **kwargs):
        if mu_true != WRONG_MU:
            return real(plan, mu_true, *args, **kwargs)
        calls.append(plan.v_r_mps)
        return _falsified(real(plan, true_mu, *args, **kwargs))

    monkeypatch.setattr(curling, "execute_shot", spy)


def _decisions(steps) -> list[tuple]:
    return [(s.v_r_mps, s.predicted_m, tuple(s.interval_m), s.mu_mean_before, s.mu_mean_after,
             s.mu_std_after) for s in steps]


@pytest.mark.parametrize("mode,refine", [("block", True), ("arm", False)])
def test_slide_task_decides_only_from_the_camera_and_the_robots_own_release(monkeypatch, mode, refine):
    kw = dict(sheet=SHEET, limits=LIMITS, seed=4, mode=mode, refine=refine)
    prior = mixture_belief([1 / 8] * 8)      # flat over the 8 classes: mean mu ~0.39
    plain = surface_aware_slides(MU, 0.48, 3, prior, **kw)
    calls: list = []
    _spy_executor(monkeypatch, calls, MU)
    spied = surface_aware_slides(WRONG_MU, 0.48, 3, prior, **kw)

    assert len(calls) == 3                                   # every real shot went through the spy
    assert _decisions(spied) == _decisions(plain)
    # the decisions changed from shot to shot, so the learning was really exercised
    assert len({s.v_r_mps for s in plain}) == 3
    assert [s.measured_stop_m for s in spied] == [s.measured_stop_m for s in plain]
    # ...while the report carries the spy's truth: it was not ignored, only not decided on
    assert all(s.outcome.mu_true == WRONG_MU for s in spied)
    assert [s.stop_m for s in spied] == pytest.approx([s.stop_m + 0.05 for s in plain])


def test_pipeline_decides_the_same_whatever_truth_the_report_is_given(monkeypatch):
    """The main job with a surface whose true mu and category are wrong: the simulator (patch,
    swipe signals, lane) is handed the real surface, the pipeline and its report the wrong one;
    the recordings' labels are wrong too, and the shot's simulator state is falsified.
    Swipes, probabilities, belief, plan and the camera's outcome must not change."""
    import policies.cell
    import policies.record
    from policies.pipeline import PipelineConfig, run_pipeline
    from robots.sim.surfaces import get_surface

    real = get_surface("pvc_board")
    fake = dataclasses.replace(real, mu_kinetic=WRONG_MU, category="metals")
    cfg = dict(shot="slide", seed=2, mode="block")
    plain = run_pipeline(PipelineConfig(surface=real, **cfg))

    def to_real(fn):
        return lambda *a, **k: fn(*[real if x is fake else x for x in a], **k)

    record_swipe = to_real(policies.record.record_swipe)

    def swipe_then_mislabel(*a, **k):
        """The real surface's signals, but the recording's labels (truth too) say otherwise."""
        rec, rep = record_swipe(*a, **k)
        return dataclasses.replace(rec, surface="spy", category=fake.category,
                                   extra={**rec.extra, "material": "spy"}), rep

    monkeypatch.setattr(policies.cell, "apply_surface", to_real(policies.cell.apply_surface))
    monkeypatch.setattr(policies.record, "record_swipe", swipe_then_mislabel)
    calls: list = []
    _spy_executor(monkeypatch, calls, real.mu_kinetic)
    spied = run_pipeline(PipelineConfig(surface=fake, **cfg))

    assert len(calls) == 2                  # the probe slide (issue 15) and the shot, both spied
    assert spied.perception["probabilities"] == plain.perception["probabilities"]
    assert spied.perception["swipes"] == plain.perception["swipes"]
    assert spied.physics == plain.physics and spied.plan == plain.plan
    camera = ("stop_a_m", "error_m", "success")
    assert [spied.outcome[k] for k in camera] == [plain.outcome[k] for k in camera]
    assert spied.surface["mu_true"] == WRONG_MU              # the report got the wrong truth
    assert spied.truth["stop_a_m"] == pytest.approx(plain.truth["stop_a_m"] + 0.05)
