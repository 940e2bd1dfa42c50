"""The main job end to end on any cell: camera -> tool -> swipe -> recording -> class
probabilities -> friction -> release plan -> shot -> outcome measured by camera (seed 001,
Fig. 1 and Sec. V).

`run_pipeline(cell, config)` strings together the project's own pieces, one stage at a time,
and reports each stage's wall time. It talks to a `robots.cell.Cell` only (the simulated one of
`robots/sim/cell.py` or the real one of `robots/real/cell.py`) and never to a simulator: tool
localisation and grasp (`policies.locate`), the recording procedure (`policies.record`), the
shipped classifier (`perception.shipped`), the friction belief and the release decision
(`reasoning.decision`, through `policies.curling.plan_shot`), the shot (`Cell.shoot`) and the
camera measurement of the stops (`policies.outcome`). The planner's rollouts use a lane
*model* handed in by the caller (`model`: `robots.sim.lane.LaneModel` from app/); without one
the analytic release is shot. What only a simulator knows (the surface, the true stops) is read
through `cell.truth()` after the last stage, for the report only.

Two sensors (`PipelineConfig.sensor`), one downstream: "xela" (the default): the handheld
XELA-Sound tool is located, grasped, swiped and put back; "force": a robot with only a 3-axis
force sensor at the flange (seed 000): no handheld tool, so no locate/grasp/put back; the arm
explores the surface with Kerzel's pressure and lateral-motion HEPs (force feedback) and
Kerzel's network gives the category probabilities (`policies.force_sensing`). From the
probabilities on (physics, shot, measure) both branches run the same code below.

A failure raises `StageError` naming the stage; the arm is stopped and the cell closed first,
so an error never leaves anything moving.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from reasoning.errors import ConfigError, CurlbotError, InfeasibleShotError

__all__ = ["PipelineConfig", "PipelineReport", "StageError", "STAGES", "FORCE_STAGES", "stages_for",
           "run_pipeline"]

STAGES = ("cell", "locate+grasp", "swipe", "classify", "put back", "probe", "physics", "shot", "measure")
#: The force-sensor branch: the classifier is loaded and checked first (a wrong checkpoint is
#: refused before anything moves), then the arm explores instead of swiping with the tool.
FORCE_STAGES = ("classifier", "cell", "explore", "classify", "probe", "physics", "shot", "measure")


def stages_for(sensor: str) -> tuple[str, ...]:
    """The stage names of a sensor's pipeline, in order."""
    return FORCE_STAGES if sensor == "force" else STAGES


class StageError(CurlbotError):
    """A pipeline stage failed; `stage` names it, the message says why and what to do."""

    def __init__(self, stage: str, cause: BaseException):
        self.stage, self.cause = stage, cause
        super().__init__(f"stage '{stage}' failed: {cause}")


@dataclass
class PipelineConfig:
    """What the main job does. Lengths [m]; probabilities [-].

    min_confidence: below this top-class probability after a swipe, the pipeline swipes again
        (up to `max_swipes`, 8 cm beside the previous track; with sensor="force" it explores
        again, 6 cm beside) and averages the probabilities; if still below, it keeps the whole
        class mixture (the decision then widens its margin over the friction spread) and says so.
    """

    shot: str = "raise"
    #: "xela": the handheld XELA-Sound tool and MTCNN; "force": only a 3-axis force sensor at
    #: the flange, Kerzel's HEPs and network (`policies.force_sensing.SENSOR_HELP`)
    sensor: str = "xela"
    #: the simulated lane's surface (for the app's simulated cell: a catalog name or None = a
    #: never-seen draw); the pipeline itself never reads it
    surface: object = None
    seed: int = 0
    noise: bool = True
    refine: bool = True
    mode: str = "arm"
    target_distance_m: float = 0.20
    min_confidence: float = 0.6
    max_swipes: int = 2
    #: what the friction belief is built from (`reasoning.fusion.FRICTION_SOURCES`): "class" (the
    #: seed's table on the class probabilities), "measured" (the swipe's friction map alone) or
    #: "fused" (the class prior x the swipe's likelihood; default). issue 15
    friction: str = "fused"
    #: a probe slide of block a on the lane (the lane camera's stop) before the shot (`policies.probe`)
    probe: bool = True
    friction_map_path: str | None = None  #: default: perception/weights/friction_map.json
    calibration_path: str | None = None
    classifier_path: str | None = None
    #: an already loaded classifier (benches, tests): used instead of loading `classifier_path`
    classifier: object = None
    materials_path: str | None = None
    record_track: bool = True
    video: bool = False          #: keep lane-camera frames of the shot (40 ms of sim time apart)
    #: stop after the perception stages (cell .. put back): the surface-aware slide task uses
    #: the class probabilities as its prior
    perceive_only: bool = False


@dataclass
class PipelineReport:
    """Everything the main job did and measured (JSON-ready through `as_dict`)."""

    config: PipelineConfig
    surface: dict = field(default_factory=dict)
    perception: dict = field(default_factory=dict)
    physics: dict = field(default_factory=dict)
    plan: dict = field(default_factory=dict)
    outcome: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)
    probe: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    shot_outcome: object = field(default=None, repr=False)   # policies.curling.ShotOutcome
    frames: list = field(default_factory=list, repr=False)   # lane-camera RGB frames of the shot
    sheet: object = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return bool(self.outcome.get("success", False))

    def as_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k not in ("shot_outcome", "sheet", "config", "frames")}
        d["config"] = {k: v for k, v in vars(self.config).items() if k != "classifier"}
        d["config"]["surface"] = self.surface.get("name")
        d["success"] = self.success
        return d


def _innermost(classifier):
    """The perception `Classifier` inside wrappers (a KerzelClassifier, a test's spy) that keep it
    as `.clf`: it carries the provenance."""
    for _ in range(4):
        if getattr(classifier, "info", None) is not None or not hasattr(classifier, "clf"):
            break
        classifier = classifier.clf
    return classifier


def _met_in_training(classifier, name: str) -> bool | None:
    """Whether the material `name` is among the classifier's fitting or validation materials (its
    provenance); None when the checkpoint does not say."""
    from perception.provenance import overlap, provenance_of

    prov = provenance_of(_innermost(classifier))
    if not (prov.get("fit") or prov.get("validation")):
        return None
    return bool(overlap(prov, [name]))


class _Stages:
    """Runs named stages, timing each and turning any error into a `StageError`."""

    def __init__(self, report: PipelineReport, on_stage: Callable[[str, str], None] | None,
                 cleanup: Callable[[], None]):
        self.report, self.on_stage, self.cleanup = report, on_stage, cleanup

    def __call__(self, name: str, fn: Callable[[], object]) -> object:
        if self.on_stage:
            self.on_stage(name, "start")
        t0 = time.perf_counter()
        try:
            out = fn()
        except StageError:
            raise
        except (CurlbotError, ValueError, RuntimeError, ArithmeticError) as exc:
            self.cleanup()
            raise StageError(name, exc) from exc
        dt = time.perf_counter() - t0          # a stage run twice (a second swipe) adds up
        self.report.timings_s[name] = round(self.report.timings_s.get(name, 0.0) + dt, 3)
        if self.on_stage:
            self.on_stage(name, "done")
        return out


def _top_and_notes(classes: list, probs_all: list, cfg: PipelineConfig, notes: list, what: str) -> tuple[np.ndarray, int]:
    probs = np.mean(probs_all, axis=0)
    top = int(np.argmax(probs))
    if probs[top] < cfg.min_confidence:
        notes.append(f"classification stayed uncertain (top {probs[top]:.2f} after {len(probs_all)} {what}); "
                     "planning on the whole class mixture, which widens the friction spread the decision "
                     "allows for")
    return probs, top


def _sense_until_confident(stage, classifier, cfg: PipelineConfig, notes: list, sense,
                           what: str, again: str) -> list[np.ndarray]:
    """Sense (`sense(k)` returns recording k), classify and average, once more while the top
    class stays below `cfg.min_confidence` (at most `cfg.max_swipes` recordings); the class
    probabilities of every recording, in order."""
    probs_all: list[np.ndarray] = []
    for k in range(cfg.max_swipes):
        rec = sense(k)
        probs_all.append(np.asarray(stage("classify", lambda: classifier.predict_proba([rec])[0]), float))
        probs = np.mean(probs_all, axis=0)
        if probs.max() >= cfg.min_confidence or k + 1 == cfg.max_swipes:
            break
        notes.append(f"low confidence ({probs.max():.4f} < {cfg.min_confidence:.2f}) after {what} {k + 1}: {again}")
    return probs_all


def _same_signal_model(classifier, signal_model: str, retrain: str, where: str = "(given object)"):
    """`classifier`, refused (`SignalModelError`) when it was trained on another signal model than
    the cell's (`Cell.signal_model`): names of simulated materials survive a change of their
    priors, so only the recorded version tells (perception/provenance.py)."""
    from perception.provenance import check_signal_model, provenance_of

    inner = _innermost(classifier)
    check_signal_model(provenance_of(inner), signal_model, where,
                       retrain_hint=f"retrain it on this cell's recordings with: {retrain}")
    return classifier


def _open_cell(cell, state: dict):
    """The cell (built now when `cell` is a factory), kept in `state` for the cleanup."""
    built = cell() if callable(cell) and not hasattr(cell, "robot") else cell
    state["cell"] = built
    return built


def _perceive_xela(cell_or_factory, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict
                   ) -> tuple[list, np.ndarray]:
    """Camera -> grasp the XELA-Sound tool -> swipe(s) -> MTCNN -> put the tool back."""
    from perception.friction import log_friction_ratio
    from perception.shipped import load_default_classifier
    from policies.force_sensing import check_classifier_for, checkpoint_kind
    from policies.locate import ensure_calibration, grasp_in_cell, place_tool
    from policies.record import RecordConfig, record_swipe

    notes = report.notes

    def build_cell():
        cell = _open_cell(cell_or_factory, state)
        ensure_calibration(cell, notes, cfg.calibration_path)
        return cell

    def check_kind():
        """A Kerzel checkpoint given to this branch is a mismatch: said plainly, before anything moves."""
        if cfg.classifier is not None:
            kind, where, mods = ("kerzel" if hasattr(cfg.classifier, "scaler") else "mtcnn", "(given object)",
                                 cfg.classifier.modalities)
        else:
            kind, head = checkpoint_kind(cfg.classifier_path)
            where, mods = str(cfg.classifier_path), head["modalities"]
        check_classifier_for("xela", kind, where, mods)

    if cfg.classifier is not None or cfg.classifier_path:
        stage("classifier", check_kind)
    cell = stage("cell", build_cell)
    # the classifier is loaded and checked against the cell's signal model before anything moves
    classifier = stage("classify", lambda: _same_signal_model(
        cfg.classifier if cfg.classifier is not None else load_default_classifier(cfg.classifier_path),
        cell.signal_model, "curlbot train --data D --config shipped (docs/shipped_model.md)",
        "(given object)" if cfg.classifier is not None else str(classifier_path_of(cfg))))
    grasp = stage("locate+grasp", lambda: grasp_in_cell(cell))
    # the cell's own swipe settings (a real cell's [swipe] section): issue 26 item 3
    rec_cfg = RecordConfig.for_cell(cell.swipe_settings(), modalities=tuple(classifier.modalities))
    site0 = cell.swipe_site()
    swipes: list[dict] = []
    recordings: list = []

    def sense(k: int):
        def swipe():
            rec, rep = record_swipe(cell, site0.beside(0.08 * k), cfg.seed * 101 + k, rec_cfg)
            if not rec.contact:
                raise CurlbotError(f"swipe {k + 1} lost contact with the surface (recording flagged "
                                   "contact=False); nothing to classify")
            return rec.validate(), rep

        rec, rep = stage("swipe", swipe)
        swipes.append({"speed_mps": rep.speed_mps, "normal_force_n": rep.normal_force_n,
                       "friction_ratio": rep.friction_ratio})
        recordings.append(rec)
        return rec

    probs_all = _sense_until_confident(stage, classifier, cfg, notes, sense,
                                       "swipe", "swiping again beside the first track")
    classes = list(classifier.classes)
    probs, top = _top_and_notes(classes, probs_all, cfg, notes, "swipe(s)")
    state["classifier"] = classifier
    report.perception = {
        "sensor": "xela", "sensor_description": "handheld XELA-Sound tool (tactile pad + microphone)",
        "classifier": "mtcnn",
        "predicted": classes[top], "probability": float(probs[top]),
        "probabilities": {c: float(v) for c, v in zip(classes, probs)}, "swipes": swipes,
        "model": "(given object)" if cfg.classifier is not None else str(classifier_path_of(cfg)),
        # the swipes the classification used: their mean log friction ratio feeds the friction map
        "log_friction_ratio": log_friction_ratio(recordings[:len(probs_all)]),
    }

    stage("put back", lambda: place_tool(cell.robot, grasp.T_base_pad))
    return classes, probs


def _perceive_force(cell_or_factory, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict
                    ) -> tuple[object, list, np.ndarray]:
    """Force sensor only (seed 000): material table and Kerzel network loaded and checked ->
    cell with the sensor mounted -> pressure + lateral HEPs on the lane's surface -> class
    probabilities. No tool, no camera. Returns (table, classes, probabilities)."""
    from reasoning.properties import load_table
    from policies.force_sensing import (DEFAULT_FORCE_CHECKPOINT, SENSOR_HELP, check_classifier_for,
                                        check_exploration, explore_cell, load_force_classifier)

    notes = report.notes
    retrain = "curlbot train-force --seed 0 (docs/kerzel.md)"

    def load():
        table = load_table(cfg.materials_path)
        if cfg.classifier is not None:
            clf = cfg.classifier
            check_classifier_for("force", "kerzel" if hasattr(clf, "scaler") else "mtcnn", "(given object)",
                                 clf.modalities)
            unknown = sorted(set(clf.classes) - set(table.names))
            if unknown:
                raise ConfigError(f"the given classifier predicts {unknown}; the physics knows {sorted(table.names)}")
            return table, clf, "(given object)"
        return (table, load_force_classifier(cfg.classifier_path, classes=table.names),
                str(cfg.classifier_path or DEFAULT_FORCE_CHECKPOINT))

    table, classifier, where = stage("classifier", load)

    def build_cell():
        cell = _open_cell(cell_or_factory, state)
        _same_signal_model(classifier, cell.signal_model, retrain, where)   # before anything moves
        state["probe"] = cell.mount_force_probe()       # with the probe's own HEP settings
        return cell

    cell = stage("cell", build_cell)
    explorations: list[dict] = []

    def sense(k: int):
        def explore():
            rec = explore_cell(cell, state["probe"], cfg.seed * 101 + 10 * k, k=k)
            return check_exploration(rec, k)

        rec = stage("explore", explore)
        fn = rec.signals["force_norm"].data
        explorations.append({"compliance_n_per_s": float(rec.extra["compliance_n_per_s"]),
                             "pre_slide_force_n": float(rec.extra["pre_slide_force_n"]),
                             "force_norm_mean_n": float(np.mean(fn)), "samples": int(len(fn))})
        return rec

    probs_all = _sense_until_confident(stage, classifier, cfg, notes, sense,
                                       "exploration", "exploring again 6 cm beside it")
    classes = list(classifier.classes)
    probs, top = _top_and_notes(classes, probs_all, cfg, notes, "exploration(s)")
    state["classifier"] = classifier
    report.perception = {
        "sensor": "force", "sensor_description": SENSOR_HELP["force"], "classifier": "kerzel",
        "predicted": classes[top], "probability": float(probs[top]),
        "probabilities": {c: float(v) for c, v in zip(classes, probs)}, "explorations": explorations,
        "model": where,
    }
    return table, classes, probs


def _material_in_training(classifier, sensor: str, name: str) -> bool | None:
    """Whether the surface `name` (simulator truth: for the report only) is among the classifier's
    fitting or validation materials; None when the checkpoint does not say."""
    if sensor == "force":
        from policies.force_sensing import trained_materials

        seen = trained_materials(classifier)
        return (name in seen) if seen else None
    return _met_in_training(classifier, name)


def run_pipeline(cell, config: PipelineConfig | None = None, *, model=None,
                 on_stage: Callable[[str, str], None] | None = None) -> PipelineReport:
    """Run the main job on `cell` (a `robots.cell.Cell`, or a factory returning one: then its
    building is stage "cell" and its errors are named so); see the module docstring.

    model: the lane model of the planner's rollouts (`robots.sim.lane.LaneModel`; None: the
    analytic release is shot, said in the notes when `config.refine` asked for more).
    `on_stage(name, "start"|"done")` reports progress. The cell is closed (arm stopped first) at
    the end and on any error.
    """
    from policies.force_sensing import SENSORS
    from reasoning.properties import load_table

    cfg = config or PipelineConfig()
    report = PipelineReport(config=cfg)
    notes = report.notes
    state: dict = {}

    def cleanup() -> None:
        c = state.pop("cell", None)
        if c is None:
            return
        try:
            c.robot.stop()
        except Exception:      # noqa: BLE001 - stopping must never mask the original error
            pass
        c.close()

    stage = _Stages(report, on_stage, cleanup)
    if cfg.sensor not in SENSORS:
        raise StageError(stages_for(cfg.sensor)[0], ConfigError(
            f"sensor {cfg.sensor!r}; expected one of {list(SENSORS)}"))
    try:
        if cfg.sensor == "force":
            table, classes, probs = _perceive_force(cell, cfg, report, stage, state)
        else:
            table = stage("cell", lambda: load_table(cfg.materials_path))
            classes, probs = _perceive_xela(cell, cfg, report, stage, state)
        cell = state["cell"]
        if cfg.perceive_only:
            _report_truth(report, cell, state, cfg)
            return report
        _shoot_and_measure(cell, cfg, report, stage, table, classes, probs, model)
        _report_truth(report, cell, state, cfg)
        return report
    finally:
        cleanup()


def _shoot_and_measure(cell, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, table, classes,
                       probs, model) -> None:
    """Perceived friction -> probe -> plan -> shot -> the lane camera's measurement."""
    from policies.curling import ShotSetup, plan_shot
    from policies.outcome import BlockNotSeen, observe_shot
    from reasoning.shots import success as shot_success

    notes = report.notes
    setup = ShotSetup.from_cell(cell, table)
    if cfg.refine and model is None:
        notes.append("no lane model was given for the planner's rollouts: the analytic release is shot")
    model = model if cfg.refine else None

    # ---------------------------------------------------------------- perceived friction and probe
    # issue 15: the belief the decision uses is built from what the robot perceived (the class
    # probabilities and the swipes' friction ratio through the friction map, `--friction`), then
    # a probe slide of block a measured by the lane camera.
    def perceive_friction():
        from perception.friction import FrictionMap
        from policies.perceived import pipeline_friction

        fmap = None
        if cfg.friction != "class" or cfg.probe:
            fmap = FrictionMap.load(cfg.friction_map_path, signal_model=cell.signal_model)
        pf = pipeline_friction(cfg.friction, classes, probs, report.perception.get("log_friction_ratio"),
                               sensor=cfg.sensor, table=table, friction_map=fmap, notes=notes)
        return pf, fmap

    def shoot(plan, seed: int):
        """The cell's shot as its lane camera saw it (no truth: the report reads that at the end)."""
        return observe_shot(cell.shoot(plan, seed=seed)), None

    probed: dict = {}
    if cfg.probe:
        def probe():
            from policies.probe import probe_slide

            pf, fmap = perceive_friction()
            after, res = probe_slide(pf, shoot, setup=setup, seed=cfg.seed * 1009 + 7,
                                     calibration=fmap.probe if fmap else None)
            report.probe = res.as_dict()
            return after

        probed["pf"] = stage("probe", probe)

    # ---------------------------------------------------------------- physics and decision
    def decide():
        pf = probed["pf"] if cfg.probe else perceive_friction()[0]
        belief = pf.belief
        sheet = setup.sheet
        target = sheet.start_m + cfg.target_distance_m if cfg.shot == "slide" else None
        decision, plan, _ = plan_shot(setup, cfg.shot, belief, target_m=target, model=model, notes=notes)
        lo, hi = pf.interval(0.9)
        report.physics = {"mu_mean": float(belief.mean), "mu_std": float(belief.std),
                          "mu_median": float(belief.median), "interval_90": [lo, hi],
                          "alpha": float(table.block_alpha), "friction_source": cfg.friction,
                          "from": pf.used, "out_of_catalog": pf.out_of_catalog,
                          "out_of_catalog_score": pf.out_of_catalog_score,
                          "mu_class_table": pf.mu_class, "probe": bool(cfg.probe)}
        report.plan = {"x_r_m": plan.x_r_m, "v_r_mps": plan.v_r_mps, "t_release_s": plan.t_release_s,
                       "analytic_v_r_mps": decision.plan.v_r_mps, "refined": model is not None,
                       "p_success": decision.p_success, "interval_m": list(decision.interval_m),
                       "target_m": target, "tee_m": sheet.tee_m, "house_radius_m": sheet.house_radius_m}
        return plan, target

    plan, target = stage("physics", decide)
    report.sheet = setup.sheet

    # ---------------------------------------------------------------- the shot and its outcome
    # the release as the robot knows it (measured TCP) and the lane camera's image at rest come
    # back as a ShotLog; the stops are measured from the image
    log = stage("shot", lambda: cell.shoot(plan, seed=cfg.seed, record=cfg.record_track, video=cfg.video))
    report.frames = list(log.frames)

    def measure():
        sheet = setup.sheet
        try:
            seen = observe_shot(log)
        except BlockNotSeen as exc:
            raise CurlbotError(f"the camera did not observe the blocks after the shot: {exc}") from exc
        if not np.isfinite(seen.stop_a_m):
            raise CurlbotError("the camera did not observe the blocks after the shot")
        sa, sb = float(seen.stop_a_m), float(seen.stop_b_m)
        ok = bool(shot_success(cfg.shot, sa, sb, sheet, target, 0.01))
        ref = target if cfg.shot == "slide" else (sheet.tee_m if cfg.shot == "raise" else sheet.house_exit_m)
        err = (sa - ref) if cfg.shot == "slide" else (sb - ref)
        report.outcome = {"stop_a_m": sa, "stop_b_m": sb, "error_m": float(err), "success": ok,
                          "measured_by": "lane camera (fiducials + colour)", "mode": cfg.mode,
                          "release_x_m": seen.release_x_m, "release_v_mps": seen.release_v_mps,
                          "release_from": seen.release_from}

    stage("measure", measure)


def _report_truth(report: PipelineReport, cell, state: dict, cfg: PipelineConfig) -> None:
    """After the last stage: what the cell's `truth()` says (a simulator's surface and stops; {} on
    a real cell), beside what the robot measured. Nothing decided reads it."""
    truth = cell.truth()
    surface = truth.get("surface") or {}
    report.surface = dict(surface)
    if surface and report.perception:
        report.perception["correct"] = report.perception["predicted"] == surface.get("category")
        report.perception["material_in_training"] = _material_in_training(
            state.get("classifier"), cfg.sensor, surface.get("name"))
    shots = truth.get("shots") or []
    if not shots or not report.outcome:
        return
    out = shots[-1]
    report.shot_outcome = out
    report.outcome["mode"] = out.mode
    sa, sb = report.outcome["stop_a_m"], report.outcome["stop_b_m"]
    report.truth = {"stop_a_m": out.stop_a_m, "stop_b_m": out.stop_b_m, "error_m": out.error_m,
                    "success": out.success,
                    "camera_error_mm": float(1e3 * np.nanmax(np.abs(
                        [sa - out.stop_a_m, (sb - out.stop_b_m) if np.isfinite(sb) else 0.0])))}
    if report.outcome["success"] != out.success:
        report.notes.append("the camera's verdict differs from the simulator's (the stop is within the "
                            "camera's error of the success boundary)")


def classifier_path_of(cfg: PipelineConfig) -> str:
    from perception.shipped import DEFAULT_CHECKPOINT
    return str(cfg.classifier_path or DEFAULT_CHECKPOINT)
