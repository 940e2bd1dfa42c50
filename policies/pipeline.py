"""The main job end to end: camera -> tool -> swipe -> recording -> class probabilities ->
friction -> release plan -> shot -> outcome measured by camera (seed 001, Fig. 1 and Sec. V).

`run_pipeline` strings together the project's own pieces, one stage at a time, and reports
each stage's wall time. Nothing here re-implements a stage: the cell (`policies.cell`), tool
localisation and grasp (`policies.locate`), the recording procedure (`policies.record`), the
shipped classifier (`perception.shipped`), the friction belief and the release decision
(`reasoning.decision`), the refinement and execution of the shot (`policies.curling`) and the
camera measurement of the stops (`policies.outcome`).

Two simulated cells, one surface: the recording stage runs in a cell whose patch is the drawn
surface, with the XELA-Sound tool's pad as the TCP; the shot stage rebuilds the cell with the
jaw centre as the TCP (the tool back on its stand) and a lane of the SAME surface (its true
friction, which the planner never sees). Both are seeded from the run's seed.

Two sensors (`PipelineConfig.sensor`), one downstream: "xela" (the default) is the above;
"force" is a robot with only a 3-axis force sensor at the flange (seed 000): no handheld tool,
so no locate/grasp/put back; the arm explores the lane's surface with Kerzel's pressure and
lateral-motion HEPs (force feedback) and Kerzel's network gives the category probabilities
(`policies.force_sensing`). From the probabilities on (physics, shot, measure) both branches
run the same code below.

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
           "draw_surface", "run_pipeline"]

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
    surface: object = None     # a catalog name, a `robots.sim.surfaces.Surface`, or None: drawn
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
    #: Called with the recording cell's World after it is built: tests use it to provoke faults
    #: (cover the marker, knock the tool over); None in normal runs.
    world_hook: Callable[[object], None] | None = None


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
        d["config"] = {k: v for k, v in vars(self.config).items() if k not in ("world_hook", "classifier")}
        d["config"]["surface"] = self.surface.get("name")
        d["success"] = self.success
        return d


#: draw_unseen seed offset of the main job's default surfaces: a user's surface is never in the
#: catalog, so by default the lane is a material drawn fresh from a category's prior, with draw
#: seeds no shipped model trained on (the shipped MTCNN: seed 0; the force network: 900001).
MAIN_JOB_DRAW_SEED = 500_000


def draw_surface(name, seed: int):
    """The lane's surface: a `Surface` as given, a catalog name, else a never-seen material:
    category `seed`'s rng picks, drawn by `draw_unseen(category, 1, MAIN_JOB_DRAW_SEED + seed)`."""
    from robots.sim import surfaces

    if name is not None and not isinstance(name, str):
        return name
    if name:
        return surfaces.get_surface(name)
    category = surfaces.CATEGORIES[int(np.random.default_rng(seed).integers(len(surfaces.CATEGORIES)))]
    return surfaces.draw_unseen(category, 1, MAIN_JOB_DRAW_SEED + int(seed))[0]


def _innermost(classifier):
    """The perception `Classifier` inside wrappers (a KerzelClassifier, a test's spy) that keep it
    as `.clf`: it carries the provenance."""
    for _ in range(4):
        if getattr(classifier, "info", None) is not None or not hasattr(classifier, "clf"):
            break
        classifier = classifier.clf
    return classifier


def _met_in_training(classifier, surface) -> bool | None:
    """Whether `surface` (simulator truth: for the report only) is among the classifier's fitting
    or validation materials (its provenance); None when the checkpoint does not say."""
    from perception.provenance import overlap, provenance_of

    prov = provenance_of(_innermost(classifier))
    if not (prov.get("fit") or prov.get("validation")):
        return None
    return bool(overlap(prov, [surface.name]))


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


def _calibration(cell_world, cell_robot, path: Path, notes: list):
    """Load the camera calibration; in simulation, make it when missing or stale (and say so)."""
    from perception.camera import CalibrationError, CameraCalibration
    from policies.cell import nominal_intrinsics, sim_calibration

    try:
        return CameraCalibration.load(path, expect=nominal_intrinsics(cell_world))
    except CalibrationError as exc:
        notes.append(f"camera calibration: {exc}; calibrated now in simulation and saved to {path}")
        cal = sim_calibration(cell_world, cell_robot)
        cal.save(path)
        return cal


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


def _same_signal_model(classifier, retrain: str, where: str = "(given object)"):
    """`classifier`, refused (`SignalModelError`) when it was trained on another signal model than
    the simulator's: names of simulated materials survive a change of their priors, so only the
    recorded version tells (perception/provenance.py)."""
    from perception.provenance import check_signal_model, provenance_of
    from robots.sim.sensors import SIGNAL_MODEL_VERSION

    inner = _innermost(classifier)
    check_signal_model(provenance_of(inner), SIGNAL_MODEL_VERSION, where,
                       retrain_hint=f"retrain it on this simulator with: {retrain}")
    return classifier


def _perceive_xela(cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict,
                   cleanup: Callable[[], None]) -> tuple[list, np.ndarray]:
    """Camera -> grasp the XELA-Sound tool -> swipe(s) -> MTCNN -> put the tool back."""
    from perception.shipped import load_default_classifier
    from perception.friction import log_friction_ratio
    from policies.cell import SimCell, apply_surface, sim_site
    from policies.force_sensing import check_classifier_for, checkpoint_kind
    from policies.locate import place_tool
    from policies.record import RecordConfig, SwipeSite, record_swipe
    from robots.sim.sensors import XelaSoundTool
    from robots.model import cache_dir
    from robots.sim.world import World
    from robots.sim_ur5 import SimUR5

    notes = report.notes

    def build_cell():
        surface = draw_surface(cfg.surface, cfg.seed)
        world = World(seed=cfg.seed)
        robot = SimUR5(world)
        state.update(cell=SimCell(world, robot, None), robot=robot, surface=surface)
        path = Path(cfg.calibration_path) if cfg.calibration_path else cache_dir() / "camera_sim.json"
        cell = state["cell"]
        cell.calibration = _calibration(world, robot, path, notes)
        apply_surface(cell.world, surface)
        if cfg.world_hook is not None:
            cfg.world_hook(world)
        report.surface = _surface_report(surface)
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
    surface = state["surface"]
    grasp = stage("locate+grasp", lambda: cell.grasp())

    classifier = stage("classify", lambda: _same_signal_model(
        cfg.classifier if cfg.classifier is not None else load_default_classifier(cfg.classifier_path),
        "curlbot train --data D --config shipped (docs/shipped_model.md)",
        "(given object)" if cfg.classifier is not None else str(classifier_path_of(cfg))))
    rec_cfg = RecordConfig(modalities=tuple(classifier.modalities))
    site0 = sim_site(cell.world, cell.robot)
    swipes: list[dict] = []
    recordings: list = []

    def sense(k: int):
        site = SwipeSite(start_xy_m=(site0.start_xy_m[0], site0.start_xy_m[1] + 0.08 * k),
                         surface_z_m=site0.surface_z_m, direction=site0.direction,
                         R_tool_down=site0.R_tool_down)

        def swipe():
            rec, rep = record_swipe(cell.robot, site, surface, cfg.seed * 101 + k, rec_cfg,
                                    patch_origin_m=cell.world.config.patch_center_xy_m,
                                    tool=None if cfg.noise else XelaSoundTool.ideal())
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
    report.perception = {
        "sensor": "xela", "sensor_description": "handheld XELA-Sound tool (tactile pad + microphone)",
        "classifier": "mtcnn",
        "predicted": classes[top], "probability": float(probs[top]),
        "probabilities": {c: float(v) for c, v in zip(classes, probs)},
        "correct": classes[top] == surface.category, "swipes": swipes,
        "material_in_training": _met_in_training(classifier, surface),
        "model": "(given object)" if cfg.classifier is not None else str(classifier_path_of(cfg)),
        # the swipes the classification used: their mean log friction ratio feeds the friction map
        "log_friction_ratio": log_friction_ratio(recordings[:len(probs_all)]),
    }

    stage("put back", lambda: place_tool(cell.robot, grasp.T_base_pad))
    cleanup()
    return classes, probs


def _perceive_force(cfg: PipelineConfig, report: PipelineReport, stage: _Stages, state: dict,
                    cleanup: Callable[[], None]) -> tuple[object, list, np.ndarray]:
    """Force sensor only (seed 000): material table and Kerzel network loaded and checked ->
    cell with the sensor mounted -> pressure + lateral HEPs on the lane's surface -> class
    probabilities. No tool, no camera. Returns (table, classes, probabilities)."""
    from reasoning.properties import load_table
    from policies.cell import SimCell
    from policies.explore import ExploreConfig, prepare_sim_sample
    from policies.force_sensing import (DEFAULT_FORCE_CHECKPOINT, SENSOR_HELP, blind, check_classifier_for,
                                        check_exploration, explore_lane_surface, load_force_classifier,
                                        mount_sensor, trained_materials)
    from robots.sim.world import World
    from robots.sim_ur5 import SimUR5

    notes = report.notes
    xcfg = ExploreConfig()

    def load():
        table = load_table(cfg.materials_path)
        if cfg.classifier is not None:
            clf = cfg.classifier
            check_classifier_for("force", "kerzel" if hasattr(clf, "scaler") else "mtcnn", "(given object)",
                                 clf.modalities)
            unknown = sorted(set(clf.classes) - set(table.names))
            if unknown:
                raise ConfigError(f"the given classifier predicts {unknown}; the physics knows {sorted(table.names)}")
            return table, _same_signal_model(clf, "curlbot train-force --seed 0 (docs/kerzel.md)")
        return table, _same_signal_model(load_force_classifier(cfg.classifier_path, classes=table.names),
                                         "curlbot train-force --seed 0 (docs/kerzel.md)",
                                         str(cfg.classifier_path or DEFAULT_FORCE_CHECKPOINT))

    table, classifier = stage("classifier", load)

    def build_cell():
        surface = draw_surface(cfg.surface, cfg.seed)
        world = World(seed=cfg.seed)
        robot = SimUR5(world)
        state.update(cell=SimCell(world, robot, None), robot=robot, surface=surface)
        mount_sensor(robot)
        prepare_sim_sample(world, surface, xcfg)   # the patch feels like the lane's surface
        if cfg.world_hook is not None:
            cfg.world_hook(world)
        report.surface = _surface_report(surface)
        return state["cell"]

    cell = stage("cell", build_cell)
    surface = state["surface"]
    explorations: list[dict] = []

    def sense(k: int):
        def explore():
            rec = explore_lane_surface(cell.robot, cell.world, surface, cfg.seed * 101 + 10 * k, k=k, config=xcfg)
            return blind(check_exploration(rec, k))

        rec = stage("explore", explore)
        fn = rec.signals["force_norm"].data
        explorations.append({"compliance_n_per_s": float(rec.extra["compliance_n_per_s"]),
                             "pre_slide_force_n": float(rec.extra["pre_slide_force_n"]),
                             "force_norm_mean_n": float(np.mean(fn)), "samples": int(len(fn))})
        return rec

    probs_all = _sense_until_confident(stage, classifier, cfg, notes, sense,
                                       "exploration", "exploring again 6 cm beside it")
    cleanup()
    classes = list(classifier.classes)
    probs, top = _top_and_notes(classes, probs_all, cfg, notes, "exploration(s)")
    seen = trained_materials(classifier)
    report.perception = {
        "sensor": "force", "sensor_description": SENSOR_HELP["force"], "classifier": "kerzel",
        "predicted": classes[top], "probability": float(probs[top]),
        "probabilities": {c: float(v) for c, v in zip(classes, probs)},
        "correct": classes[top] == surface.category, "explorations": explorations,
        "material_in_training": (surface.name in seen) if seen else None,
        "model": "(given object)" if cfg.classifier is not None else str(cfg.classifier_path or
                                                                         DEFAULT_FORCE_CHECKPOINT),
    }
    return table, classes, probs


def _surface_report(surface) -> dict:
    return {"name": surface.name, "category": surface.category, "mu_true": float(surface.mu_kinetic),
            "source": "simulation truth"}


def run_pipeline(config: PipelineConfig | None = None,
                 on_stage: Callable[[str, str], None] | None = None) -> PipelineReport:
    """Run the main job in simulation; see the module docstring. `on_stage(name, "start"|"done")`
    reports progress."""
    from policies.curling import (NoiseModel, arm_limits_for, execute_shot, refine_release,
                                  sheet_for_world)
    from policies.force_sensing import SENSORS
    from reasoning.decision import choose_release
    from reasoning.properties import load_table
    from reasoning.shots import success as shot_success

    cfg = config or PipelineConfig()
    report = PipelineReport(config=cfg)
    notes = report.notes
    state: dict = {}

    def cleanup() -> None:
        robot = state.get("robot")
        if robot is not None:
            try:
                robot.stop()
            except Exception:      # noqa: BLE001 - stopping must never mask the original error
                pass
        cell = state.pop("cell", None)
        if cell is not None:
            cell.close()

    stage = _Stages(report, on_stage, cleanup)
    if cfg.sensor not in SENSORS:
        raise StageError(stages_for(cfg.sensor)[0], ConfigError(
            f"sensor {cfg.sensor!r}; expected one of {list(SENSORS)}"))
    if cfg.sensor == "force":
        table, classes, probs = _perceive_force(cfg, report, stage, state, cleanup)
    else:
        table = stage("cell", lambda: load_table(cfg.materials_path))
        classes, probs = _perceive_xela(cfg, report, stage, state, cleanup)
    if cfg.perceive_only:
        return report
    surface = state["surface"]

    # ---------------------------------------------------------------- perceived friction and probe
    # issue 15: the belief the decision uses is built from what the robot perceived (the class
    # probabilities and the swipes' friction ratio through the friction map, `--friction`), then
    # a probe slide of block a measured by the lane camera. The surface's true mu goes to the
    # executor of the probe only (the simulated lane), never into a plan or an update.
    def perceive_friction():
        from perception.friction import FrictionMap
        from policies.perceived import pipeline_friction
        from robots.sim.sensors import SIGNAL_MODEL_VERSION

        fmap = None
        if cfg.friction != "class" or cfg.probe:
            fmap = FrictionMap.load(cfg.friction_map_path, signal_model=SIGNAL_MODEL_VERSION)
        pf = pipeline_friction(cfg.friction, classes, probs, report.perception.get("log_friction_ratio"),
                               sensor=cfg.sensor, table=table, friction_map=fmap, notes=notes)
        return pf, fmap

    probed: dict = {}
    if cfg.probe:
        def probe():
            from policies.probe import probe_slide

            pf, fmap = perceive_friction()
            sheet = sheet_for_world(block_size_m=table.block.size_m)
            after, res = probe_slide(pf, surface.mu_kinetic, sheet=sheet, limits=arm_limits_for(),
                                     noise=NoiseModel() if cfg.noise else NoiseModel.off(),
                                     seed=cfg.seed * 1009 + 7, mode=cfg.mode, alpha=table.block_alpha,
                                     m_kg=table.block.mass_kg, calibration=fmap.probe if fmap else None)
            report.probe = res.as_dict()
            return after

        probed["pf"] = stage("probe", probe)

    # ---------------------------------------------------------------- physics and decision
    def decide():
        sheet = sheet_for_world(block_size_m=table.block.size_m)
        limits = arm_limits_for()
        noise = NoiseModel() if cfg.noise else NoiseModel.off()
        pf = probed["pf"] if cfg.probe else perceive_friction()[0]
        belief = pf.belief
        target = sheet.start_m + cfg.target_distance_m if cfg.shot == "slide" else None
        decision = choose_release(cfg.shot, belief, alpha=table.block_alpha, m_a_kg=table.block.mass_kg,
                                  m_b_kg=table.block.mass_kg, limits=limits, sheet=sheet,
                                  target_m=target, sigma_m=noise.outcome_sigma_m(0.2))
        plan, rollouts = decision.plan, []
        if cfg.refine:
            try:
                plan, rollouts = refine_release(plan, sheet, limits, alpha=table.block_alpha,
                                                m_a_kg=table.block.mass_kg, m_b_kg=table.block.mass_kg,
                                                mode=cfg.mode)
            except InfeasibleShotError as exc:
                # the re-aimed speed crosses a limit (e.g. the clearance to b); the decision's own
                # plan is feasible and was chosen for P(success): shoot that one, and say so
                notes.append(f"refinement kept the decision's plan: {exc}")
        lo, hi = pf.interval(0.9)
        report.physics = {"mu_mean": float(belief.mean), "mu_std": float(belief.std),
                          "mu_median": float(belief.median), "interval_90": [lo, hi],
                          "alpha": float(table.block_alpha), "friction_source": cfg.friction,
                          "from": pf.used, "out_of_catalog": pf.out_of_catalog,
                          "out_of_catalog_score": pf.out_of_catalog_score,
                          "mu_class_table": pf.mu_class, "probe": bool(cfg.probe)}
        report.plan = {"x_r_m": plan.x_r_m, "v_r_mps": plan.v_r_mps, "t_release_s": plan.t_release_s,
                       "analytic_v_r_mps": decision.plan.v_r_mps, "refined": cfg.refine,
                       "p_success": decision.p_success, "interval_m": list(decision.interval_m),
                       "target_m": target, "tee_m": sheet.tee_m, "house_radius_m": sheet.house_radius_m}
        return sheet, limits, noise, plan, target

    sheet, limits, noise, plan, target = stage("physics", decide)
    report.sheet = sheet

    # ---------------------------------------------------------------- the shot and its outcome
    # measure=True: the release as the robot knows it (measured TCP) and the stops as the lane
    # camera sees them come back as `out.observation`; the simulator's state is for `truth` only
    out = stage("shot", lambda: execute_shot(
        plan, surface.mu_kinetic, sheet, alpha=table.block_alpha, m_a_kg=table.block.mass_kg,
        m_b_kg=table.block.mass_kg, noise=noise, seed=cfg.seed, mode=cfg.mode, limits=limits,
        record=cfg.record_track, measure=True,
        on_frame=(lambda world: report.frames.append(world.render_camera("lane"))) if cfg.video else None))
    report.shot_outcome = out

    def measure():
        seen = out.observation
        if seen is None or not np.isfinite(seen.stop_a_m):
            raise CurlbotError("the camera did not observe the blocks after the shot")
        sa, sb = float(seen.stop_a_m), float(seen.stop_b_m)
        ok = bool(shot_success(cfg.shot, sa, sb, sheet, target, 0.01))
        ref = target if cfg.shot == "slide" else (sheet.tee_m if cfg.shot == "raise" else sheet.house_exit_m)
        err = (sa - ref) if cfg.shot == "slide" else (sb - ref)
        report.outcome = {"stop_a_m": sa, "stop_b_m": sb, "error_m": float(err), "success": ok,
                          "measured_by": "lane camera (fiducials + colour)", "mode": out.mode,
                          "release_x_m": seen.release_x_m, "release_v_mps": seen.release_v_mps,
                          "release_from": seen.release_from}
        report.truth = {"stop_a_m": out.stop_a_m, "stop_b_m": out.stop_b_m, "error_m": out.error_m,
                        "success": out.success,
                        "camera_error_mm": float(1e3 * np.nanmax(np.abs(
                            [sa - out.stop_a_m, (sb - out.stop_b_m) if np.isfinite(sb) else 0.0])))}
        if ok != out.success:
            notes.append("the camera's verdict differs from the simulator's (the stop is within the "
                         "camera's error of the success boundary)")

    stage("measure", measure)
    return report


def classifier_path_of(cfg: PipelineConfig) -> str:
    from perception.shipped import DEFAULT_CHECKPOINT
    return str(cfg.classifier_path or DEFAULT_CHECKPOINT)
