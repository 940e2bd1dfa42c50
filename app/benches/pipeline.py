"""`curlbot bench pipeline --trials N`: the main job over random surfaces, per shot type.

Each trial runs `policies.pipeline.run_pipeline` with its own seed: the lane's surface is drawn
from the catalog, or (every other trial with --unseen) a material never seen in training is
drawn with `robots.sim.surfaces.draw_unseen`. Prints per shot type the success rate (judged
from the camera's measurement), the mean |distance error|, the classification accuracy inside
the pipeline (overall, and on seen / never-seen materials), and the wall time per stage.

`--sensor force` runs the force-sensor branch (Kerzel's HEPs and network, no handheld tool);
`--sensor both` runs the XELA-Sound branch and the force branch on the SAME seeds and surfaces
and prints them side by side (`side_by_side`). The classifier of each branch is loaded once.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

NAME = "pipeline"
HELP = "the main job end to end over random surfaces: success, distance error, accuracy, stage times"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=5, help="runs per shot type (default 5)")
    parser.add_argument("--shots", nargs="+", default=["slide", "raise", "takeout"],
                        choices=["slide", "raise", "takeout"], help="shot types (default all)")
    parser.add_argument("--seed", type=int, default=1000, help="first trial seed (default 1000)")
    parser.add_argument("--unseen", action="store_true",
                        help="every other trial on a newly drawn (never trained on) material")
    parser.add_argument("--sensor", choices=["xela", "force", "both"], default="xela",
                        help="xela: the XELA-Sound tool + MTCNN (default); force: only a 3-axis force "
                             "sensor at the flange (Kerzel's HEPs and network); both: side by side")


def _mean(x) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def _classifier(sensor: str):
    if sensor == "force":
        from policies.force_sensing import load_force_classifier
        from reasoning.properties import load_table
        return load_force_classifier(classes=load_table().names)
    from perception.shipped import load_default_classifier
    return load_default_classifier()


def run(args: argparse.Namespace) -> dict:
    from tqdm import tqdm

    from policies.pipeline import PipelineConfig, StageError, run_pipeline
    from robots.sim import surfaces

    sensors = ["xela", "force"] if args.sensor == "both" else [args.sensor]
    classifiers = {s: _classifier(s) for s in sensors}
    cats = sorted({s.category for s in surfaces.catalog().values()})
    per: dict = {s: {} for s in sensors}
    bar = tqdm(total=args.trials * len(args.shots) * len(sensors), desc="pipeline trials", unit="run")
    for sensor in sensors:
        for shot in args.shots:
            ok, errs, failures, stages, walls = [], [], [], {}, []
            correct = {"seen": [], "unseen": []}
            success = {"seen": [], "unseen": []}
            for i in range(args.trials):
                seed = args.seed + i
                surface, which = None, "seen"
                if args.unseen and i % 2 == 1:
                    cat = cats[seed % len(cats)]
                    surface, which = surfaces.draw_unseen(cat, 1, seed)[0], "unseen"
                t0 = time.perf_counter()
                try:
                    rep = run_pipeline(PipelineConfig(shot=shot, sensor=sensor, surface=surface, seed=seed,
                                                      classifier=classifiers[sensor]))
                except StageError as exc:
                    failures.append(f"seed {seed}: {exc}")
                    ok.append(False)
                    success[which].append(False)
                    bar.update(1)
                    continue
                walls.append(time.perf_counter() - t0)
                ok.append(rep.success)
                success[which].append(rep.success)
                errs.append(abs(rep.outcome["error_m"]))
                correct[which].append(bool(rep.perception["correct"]))
                for k, v in rep.timings_s.items():
                    stages.setdefault(k, []).append(v)
                bar.update(1)
            per[sensor][shot] = {
                "trials": args.trials, "sensor": sensor, "success_rate": _mean(ok),
                "success_rate_seen": _mean(success["seen"]), "success_rate_unseen": _mean(success["unseen"]),
                "mean_abs_error_m": _mean(errs),
                "classification_accuracy": _mean(correct["seen"] + correct["unseen"]),
                "classification_accuracy_seen": _mean(correct["seen"]),
                "classification_accuracy_unseen": _mean(correct["unseen"]),
                "wall_s_median": float(np.median(walls)) if walls else float("nan"),
                "stage_s_median": {k: float(np.median(v)) for k, v in stages.items()},
                "failures": failures,
            }
    bar.close()
    note = ("success is judged from the lane camera's measurement of the stops; noise model on; "
            "classifiers: the shipped ones (xela: perception/weights/mtcnn_sim_sfn.pt, force: "
            "perception/weights/kerzel_sim_force.pt); 'seen' = a catalog surface, 'unseen' = drawn "
            "from its category's prior with the trial seed (never trained on)")
    if len(sensors) == 1:     # the single-sensor layout: one entry per shot type
        result = dict(per[sensors[0]])
    else:
        keys = ("success_rate", "success_rate_seen", "success_rate_unseen", "mean_abs_error_m",
                "classification_accuracy_seen", "classification_accuracy_unseen", "wall_s_median")
        result = {**per, "side_by_side": {shot: {k: {s: per[s][shot][k] for s in sensors} for k in keys}
                                          for shot in args.shots}}
    result["note"] = note
    return result
