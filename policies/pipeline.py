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

Checked before the first motion (issue 23): the whole `PipelineConfig` by `validate_config`
(one `ConfigError` line naming the field and its flag, the value and what is valid) before any
stage; the classifier, the material table and (stage "cell") the friction map before anything
moves; then stage "plan check" decides, from the cell's own limits and lane and the material
table's whole friction range, what no surface could make feasible (`check_plans`: a slide target
off the lane or beyond the arm's speed on every class); what needs the surface's friction is
decided with the perceived belief before the probe slide moves a block (`probe`), and with the
probe's belief in "physics". `curlbot curl --check` runs these checks and moves nothing.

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

__all__ = ["PipelineConfig", "PipelineReport", "StageError", "STAGES", "FORCE_STAGES", "MODES", "FIELD_FLAGS",
           "stages_for", "validate_config", "slide_target", "check_plans", "load_classifier", "run_pipeline"]

#: In the order they run. "classifier": the material table and the classifier loaded and checked
#: (a wrong checkpoint is refused before the cell is built); "cell": built, the classifier's
#: signal model and the friction map checked against it; "plan check": `check_plans`, before the
#: first motion. The camera calibration (a simulated cell calibrates when none is stored) opens
#: "locate+grasp".
STAGES = ("classifier", "cell", "plan check", "locate+grasp", "swipe", "classify", "put back", "probe", "physics",
          "shot", "measure")
#: The force-sensor branch: the arm explores instead of swiping with the tool.
FORCE_STAGES = ("classifier", "cell", "plan check", "explore", "classify", "probe", "physics", "shot", "measure")
#: How a cell delivers a shot: "arm" (the arm carries and releases the block) or "block" (a
#: simulated cell gives the planned release state to the block).
MODES = ("arm", "block")
#: The command-line flag of each `PipelineConfig` field (errors name both).
FIELD_FLAGS = {"shot": "--shot", "sensor": "--sensor", "seed": "--seed", "mode": "--mode",
               "target_distance_m": "--target-distance", "min_confidence": "--min-confidence",
               "friction": "--friction", "probe": "--no-probe", "noise": "--no-noise", "refine": "--analytic",
               "calibration_path": "--calibration", "classifier_path": "--classifier",
               "materials_path": "--materials", "video": "--video"}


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
    #: what a check-only run (`run_pipeline(..., check_only=True)`, `curlbot curl --check`) checked
    checks: list = field(default_factory=list)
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
        if not d["checks"]:
            d.pop("checks")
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


def _field(name: str) -> str:
    flag = FIELD_FLAGS.get(name)
    return f"{flag} ({name})" if flag else name


def _bad(name: str, value, expected: str) -> ConfigError:
    return ConfigError(f"{_field(name)} {value!r}: expected {expected}")


def validate_config(cfg: PipelineConfig) -> PipelineConfig:
    """Every value of `cfg` checked before anything is built or moved; the first wrong one raises
    `ConfigError` naming the field (and its command-line flag), the value and what is valid.
    Files named must exist (the camera calibration may be missing: a simulated cell makes it)."""
    import math

    from policies.force_sensing import SENSORS
    from reasoning.fusion import FRICTION_SOURCES
    from reasoning.seeds import MAIN_JOB
    from reasoning.shots import SHOTS

    for name, options in (("shot", SHOTS), ("sensor", SENSORS), ("friction", FRICTION_SOURCES), ("mode", MODES)):
        if getattr(cfg, name) not in options:
            raise _bad(name, getattr(cfg, name), f"one of {', '.join(options)}")
    for name in ("noise", "refine", "probe", "record_track", "video", "perceive_only"):
        if not isinstance(getattr(cfg, name), bool):
            raise _bad(name, getattr(cfg, name), "True or False")
    seed = cfg.seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise _bad("seed", seed, "a non-negative integer")
    if cfg.surface is None and int(seed) >= MAIN_JOB.size:
        # the lane is drawn with the seed: it must stay in the main job's own draw family
        raise _bad("seed", seed, f"an integer in [0, {MAIN_JOB.size}): without --surface the simulated lane is drawn "
                                 f"with draw_unseen seed {MAIN_JOB.lo} + seed, the {MAIN_JOB.describe()}; other "
                                 "draw seeds are training, calibration or evaluation materials (reasoning/seeds.py)")
    def number(name: str) -> float:
        v = getattr(cfg, name)
        ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)
        return float(v) if ok else math.nan

    if not number("target_distance_m") > 0:                  # NaN (not a finite number) fails too
        raise _bad("target_distance_m", cfg.target_distance_m, "a finite distance > 0 m")
    if not 0.0 <= number("min_confidence") <= 1.0:
        raise _bad("min_confidence", cfg.min_confidence, "a probability in [0, 1]")
    if isinstance(cfg.max_swipes, bool) or not isinstance(cfg.max_swipes, int) or cfg.max_swipes < 1:
        raise _bad("max_swipes", cfg.max_swipes, "an integer >= 1")
    needs_map = cfg.friction != "class" or cfg.probe
    for name, used in (("classifier_path", cfg.classifier is None), ("materials_path", True),
                       ("friction_map_path", needs_map and not cfg.perceive_only)):
        path = getattr(cfg, name)
        if path is not None and used and not Path(path).is_file():
            raise _bad(name, str(path), "an existing file" + ("" if Path(path).exists() else " (no such file)"))
    if cfg.calibration_path is not None and Path(cfg.calibration_path).is_dir():
        raise _bad("calibration_path", str(cfg.calibration_path), "a file (it is a directory)")
    if cfg.classifier is not None and not (hasattr(cfg.classifier, "predict_proba") and hasattr(cfg.classifier, "classes")):
        raise _bad("classifier", type(cfg.classifier).__name__, "a loaded classifier (predict_proba, classes)")
    return cfg


def load_classifier(cfg: PipelineConfig):
    """(material table, classifier, where it came from) for `cfg`'s sensor: the classifier's kind
    checked against the sensor (an MTCNN for "xela", a Kerzel network for "force") and its classes
    against the table's, before any cell is built."""
    from reasoning.properties import load_table
    from perception.shipped import load_default_classifier
    from policies.force_sensing import (DEFAULT_FORCE_CHECKPOINT, check_classifier_for, checkpoint_kind,
                                        load_force_classifier)

    table = load_table(cfg.materials_path)
    if cfg.classifier is not None:
        clf, where = cfg.classifier, "(given object)"
        check_classifier_for(cfg.sensor, "kerzel" if hasattr(clf, "scaler") else "mtcnn", where, clf.modalities)
    elif cfg.sensor == "force":
        where = str(cfg.classifier_path or DEFAULT_FORCE_CHECKPOINT)
        clf = load_force_classifier(cfg.classifier_path, classes=table.names)
    else:
        where = classifier_path_of(cfg)
        if cfg.classifier_path:
            kind, head = checkpoint_kind(cfg.classifier_path)
            check_classifier_for("xela", kind, where, head["modalities"])
        clf = load_default_classifier(cfg.classifier_path)
    unknown = sorted(set(clf.classes) - set(table.names))
    if unknown:
        raise ConfigError(f"classifier {where} predicts {unknown}; the physics ({cfg.materials_path or 'reasoning/materials.toml'}) "
                          f"knows {sorted(table.names)}")
    return table, clf, where


def slide_target(sheet, distance_m: float) -> float:
    """The slide's target on `sheet` [m], `distance_m` beyond the grasp point; `ConfigError`
    naming --target-distance when the block could not stop there on this lane."""
    try:
        return sheet.check_target(sheet.start_m + float(distance_m))
    except ConfigError as exc:
        room = sheet.lane_end_m - sheet.block_size_m / 2 - sheet.start_m
        raise _bad("target_distance_m", distance_m, f"0 < d <= {room:.3f} m from the grasp point ({exc})") from None


def check_plans(setup, cfg: PipelineConfig, table, belief=None, when: str = "before the first motion") -> object:
    """The shot of `cfg` decided on `belief` (default: the material table's whole friction range,
    every class alike) with the cell's limits and lane (`setup`, `policies.curling.ShotSetup`),
    the analytic release only: a slide target off the lane is a `ConfigError` naming
    --target-distance, a shot no release within the arm's limits can make on this belief an
    `InfeasibleShotError` naming the binding limit and `when` it was refused. Returns the decision."""
    from policies.curling import plan_shot
    from reasoning.decision import mixture_belief

    target = slide_target(setup.sheet, cfg.target_distance_m) if cfg.shot == "slide" else None
    if belief is None:
        belief = mixture_belief({c: 1.0 for c in table.names}, table)
    try:
        decision, _, _ = plan_shot(setup, cfg.shot, belief, target_m=target)
    except InfeasibleShotError as exc:
        raise InfeasibleShotError(f"{exc}; refused {when}") from exc
    return decision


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
    class stays below `cfg.min_confidence` (at most `cfg.max_swipes` recordings: the rule of
    `policies.confidence`, shared with the friction map's calibration); the class probabilities
    of every recording, in order."""
    from policies.confidence import sense_until_confident

    def classify(k: int) -> np.ndarray:
        rec = sense(k)
        return stage("classify", lambda: classifier.predict_proba([rec])[0])

    def unsure(n: int, top: float) -> None:
        notes.append(f"low confidence ({top:.4f} < {cfg.min_confidence:.2f}) after {what} {n}: {again}")

    return sense_until_confident(classify, cfg.min_confidence, cfg.max_swipes, unsure)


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


def _perceive_xela(cell, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict,
                   classifier, where: str) -> tuple[list, np.ndarray]:
    """Camera -> grasp the XELA-Sound tool -> swipe(s) -> MTCNN -> put the tool back."""
    from perception.friction import log_friction_ratio
    from policies.locate import ensure_calibration, grasp_in_cell, place_tool
    from policies.record import RecordConfig, record_swipe

    notes = report.notes

    def locate_and_grasp():
        ensure_calibration(cell, notes, cfg.calibration_path)     # a simulated cell calibrates if none is stored
        return grasp_in_cell(cell)

    grasp = stage("locate+grasp", locate_and_grasp)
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
        "model": where,
        # the swipes the classification used: their mean log friction ratio feeds the friction map
        "log_friction_ratio": log_friction_ratio(recordings[:len(probs_all)]),
    }

    stage("put back", lambda: place_tool(cell.robot, grasp.T_base_pad))
    return classes, probs


def _perceive_force(cell, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict,
                    classifier, where: str) -> tuple[list, np.ndarray]:
    """Force sensor only (seed 000): the pressure + lateral HEPs on the lane's surface with the
    force sensor the "cell" stage mounted -> Kerzel's network -> class probabilities. No tool, no
    camera. Returns (classes, probabilities)."""
    from policies.force_sensing import SENSOR_HELP, check_exploration, explore_cell

    notes = report.notes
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
    return classes, probs


def training_encounters(name: str, classifier, sensor: str, friction_map=None, probed: bool = False
                        ) -> dict[str, bool | None]:
    """Whether each artefact the job used met the material `name` (simulator truth: for the
    report only) while it was fitted or calibrated: the classifier (the MTCNN's provenance, the
    force network's trained materials and draw seed), the friction map (its calibration
    materials, else its recorded draw seed) and, when the probe ran, the probe's calibration.
    None for an artefact whose record does not say."""
    from perception.provenance import met_in

    out: dict[str, bool | None] = {}
    if classifier is not None:
        if sensor == "force":
            from policies.force_sensing import trained_materials

            inner = _innermost(classifier)
            fp = (getattr(inner, "info", None) or {}).get("force_pipeline", {})
            draws = ({int(fp["draw_seed"]): int(fp["draw_per_category"])}
                     if isinstance(fp.get("draw_seed"), int) and isinstance(fp.get("draw_per_category"), int) else None)
            out["force network"] = met_in(name, trained_materials(classifier) or None, draws)
        else:
            out["classifier"] = _met_in_training(classifier, name)
    if friction_map is not None:
        met = friction_map.met(name)
        out["friction map"] = met["friction map"]
        if probed:
            out["probe calibration"] = met.get("probe calibration")
    return out


def _any_met(encounters: dict) -> bool | None:
    """True when any artefact met the material, False when every one says it did not, else None."""
    vals = list(encounters.values())
    if any(v is True for v in vals):
        return True
    return False if vals and all(v is False for v in vals) else None


def run_pipeline(cell, config: PipelineConfig | None = None, *, model=None,
                 on_stage: Callable[[str, str], None] | None = None, check_only: bool = False) -> PipelineReport:
    """Run the main job on `cell` (a `robots.cell.Cell`, or a factory returning one: then its
    building is stage "cell" and its errors are named so); see the module docstring.

    model: the lane model of the planner's rollouts (`robots.sim.lane.LaneModel`; None: the
    analytic release is shot, said in the notes when `config.refine` asked for more).
    `on_stage(name, "start"|"done")` reports progress. The cell is closed (arm stopped first) at
    the end and on any error. `check_only`: the stages that move nothing (classifier, cell, plan
    check) and the camera calibration's store read, what each checked in `report.checks`; then stop.
    """
    cfg = config or PipelineConfig()
    report = PipelineReport(config=cfg)
    state: dict = {}
    factory = cell

    def cleanup() -> None:
        c = state.pop("cell", None)
        if c is None:
            return
        try:
            c.robot.stop()
        except Exception:      # noqa: BLE001 - stopping must never mask the original error
            pass
        c.close()

    validate_config(cfg)                 # every value, before anything is built or moved
    stage = _Stages(report, on_stage, cleanup)
    try:
        table, classifier, where = stage("classifier", lambda: load_classifier(cfg))
        state["classifier"] = classifier
        cell = stage("cell", lambda: _build_cell(factory, cfg, classifier, where, state, report.notes))
        if not cfg.perceive_only:
            from policies.curling import ShotSetup

            decision = stage("plan check", lambda: check_plans(ShotSetup.from_cell(cell, table), cfg, table))
        if check_only:
            _record_checks(report, cfg, cell, table, classifier, where, state,
                           None if cfg.perceive_only else decision)
            return report
        if cfg.sensor == "force":
            classes, probs = _perceive_force(cell, cfg, report, stage, state, classifier, where)
        else:
            classes, probs = _perceive_xela(cell, cfg, report, stage, state, classifier, where)
        if cfg.perceive_only:
            _report_truth(report, cell, state, cfg)
            return report
        _shoot_and_measure(cell, cfg, report, stage, table, classes, probs, model, state)
        _report_truth(report, cell, state, cfg)
        return report
    finally:
        cleanup()


def _record_checks(report: PipelineReport, cfg: PipelineConfig, cell, table, classifier, where: str, state: dict,
                   decision) -> None:
    """What a check-only run checked, one line each, into `report.checks` (nothing moved)."""
    from perception.provenance import provenance_of
    from reasoning.seeds import MAIN_JOB

    c = report.checks
    lane = (f"the lane drawn with draw_unseen seed {MAIN_JOB.lo + int(cfg.seed)}, {MAIN_JOB.describe()}"
            if cfg.surface is None else f"the lane's surface given ({getattr(cfg.surface, 'name', cfg.surface)})")
    c.append(f"configuration: shot {cfg.shot}, sensor {cfg.sensor}, friction {cfg.friction}, probe "
             f"{'on' if cfg.probe else 'off'}, mode {cfg.mode}, seed {cfg.seed} ({lane}), min confidence "
             f"{cfg.min_confidence}, up to {cfg.max_swipes} swipe(s): valid")
    c.append(f"material table {cfg.materials_path or 'reasoning/materials.toml'}: {len(table.names)} classes")
    c.append(f"classifier {where}: {'Kerzel network' if cfg.sensor == 'force' else 'MTCNN'} for sensor {cfg.sensor}, "
             f"signal model {provenance_of(_innermost(classifier)).get('signal_model')} = the cell's "
             f"{cell.signal_model}, its classes known to the table")
    fmap = state.get("fmap")
    if fmap is not None:
        other = any(n.startswith("the friction map was calibrated on another") for n in report.notes)
        reads = ("" if cfg.sensor != "xela" else ", calibrated on ANOTHER classifier's probabilities (note below)"
                 if other else ", its classes and calibration classifier those of this one")
        c.append(f"friction map {cfg.friction_map_path or 'perception/weights/friction_map.json'}: signal model "
                 f"{fmap.provenance.get('signal_model')} = the cell's"
                 + (", with a probe calibration" if fmap.probe else ", NO probe calibration") + reads)
    else:
        c.append("friction map: not used (--friction class --no-probe)")
    c.extend(f"note: {n}" for n in report.notes)
    if cfg.sensor == "xela":
        from perception.camera import CalibrationError, CameraCalibration
        from policies.locate import nominal_intrinsics

        path = Path(cfg.calibration_path or cell.calibration_path)
        try:
            CameraCalibration.load(path, expect=nominal_intrinsics(cell))
            c.append(f"camera calibration {path}: read, matches the camera")
        except CalibrationError as exc:
            can = getattr(cell, "can_self_calibrate", True)
            c.append(f"camera calibration {path}: {exc}; " + ("the simulated cell calibrates on the first run"
                                                                if can else "calibrate it first (curlbot calibrate)"))
            if not can:
                raise
    if decision is not None:
        target = f" to {decision.plan.target_m:.3f} m" if cfg.shot == "slide" else ""
        c.append(f"plan: {cfg.shot}{target} on the table's whole friction range (every class alike) within the "
                 f"cell's limits: feasible, release {decision.plan.v_r_mps:.3f} m/s, P(success) "
                 f"{decision.p_success:.2f}; what depends on the surface's friction is decided once it is sensed, "
                 "before the probe slide moves a block")


def _build_cell(cell_or_factory, cfg: PipelineConfig, classifier, where: str, state: dict, notes: list):
    """The cell, built; the classifier checked against its signal model, the friction map (when
    the job uses it) loaded for it, the force sensor mounted (sensor "force"): nothing moves."""
    cell = _open_cell(cell_or_factory, state)
    retrain = ("curlbot train-force --seed 0 (docs/kerzel.md)" if cfg.sensor == "force"
               else "curlbot train --data D --config shipped (docs/shipped_model.md)")
    _same_signal_model(classifier, cell.signal_model, retrain, where)
    if (cfg.friction != "class" or cfg.probe) and not cfg.perceive_only:
        from perception.friction import FrictionMap

        fmap = state["fmap"] = FrictionMap.load(cfg.friction_map_path, signal_model=cell.signal_model)
        if cfg.sensor == "xela":        # the map reads the MTCNN's probabilities (the force branch: the class table)
            note = fmap.check_classifier(classifier.classes, None if cfg.classifier is not None else where, where)
            if note:
                notes.append(note)
    if cfg.sensor == "force":
        state["probe"] = cell.mount_force_probe()       # with the probe's own HEP settings
    return cell


def _shoot_and_measure(cell, cfg: PipelineConfig, report: PipelineReport, stage: _Stages, table, classes,
                       probs, model, state: dict) -> None:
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
        from policies.perceived import pipeline_friction

        fmap = state.get("fmap")             # loaded and checked in stage "cell"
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
            # what the perceived belief already rules out is refused before the probe moves a block
            check_plans(setup, cfg, table, belief=pf.belief, when="before the probe slide moved a block (on the "
                        "perceived friction)")
            state["probed"] = True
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
        met = training_encounters(surface.get("name"), state.get("classifier"), cfg.sensor, state.get("fmap"),
                                  probed=bool(state.get("probed")))
        report.perception["material_in_training"] = _any_met(met)
        report.perception["met_in_training_by"] = met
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
