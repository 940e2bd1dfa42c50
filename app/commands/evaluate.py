"""`curlbot evaluate`: cross-validation (unknown-material k-fold, leave-one-material-out or
known-material splits) with metrics as JSON and a confusion-matrix PNG, the classical baselines
(MFCC statistics + centroid / k-NN / logistic regression, and the signal ceiling: classical
signal features + gradient boosting) scored on the same splits beside the network; or, with `--checkpoint`, a trained model scored on
a dataset, refusing (or, with `--mark-overlap`, marking) recordings of materials the checkpoint
was trained or validated on."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from app.argtypes import input_of, int_at_least, nonneg_int, output_dir, positive_int
from perception.atomic import METRICS_JSON, PNG, TORCH_CHECKPOINT, write_text_atomically
from app.commands.train import add_config_arguments, config_from_args

BASELINES = ("mfcc-stats-centroid", "mfcc-stats-knn", "mfcc-stats-logreg")
#: The signal ceiling (perception.models.signal_ceiling: spectral/MFCC statistics of audio-rate
#: streams, level/spread/slope/spectra of tactile ones, gradient boosting), scored on the same splits.
SIGNAL_CEILING = "signal-ceiling"


def _score_checkpoint(args: argparse.Namespace) -> tuple[dict, list[str]]:
    import numpy as np

    from app.commands.dataset import load_recordings
    from perception.evaluation import classification_metrics
    from perception.probability import expected_calibration_error
    from perception.provenance import check_signal_model, overlap, refuse_overlap
    from perception.training import Classifier, labels_of

    clf = Classifier.load(args.checkpoint)
    prov = clf.provenance
    check_signal_model(prov, args.expect_signal_model, args.checkpoint,
                       retrain_hint=f"retrain it (curlbot train --out {args.checkpoint}) on recordings of signal model "
                                    f"{args.expect_signal_model}")
    ds = load_recordings(args.data, clf.modalities)
    recs = ds.recordings
    if not args.mark_overlap:
        refuse_overlap(prov, recs, args.checkpoint)
    probs = clf.predict_proba(recs)
    labels = labels_of(recs, clf.config.label)
    met = {h["name"] for h in overlap(prov, recs)}
    seen = [r.material in met or r.surface in met for r in recs]

    def score(idx):
        keep = [i for i in idx if labels[i] in clf.classes]
        if not keep:
            return None
        y = np.array([clf.classes.index(labels[i]) for i in keep])
        m = classification_metrics(y, probs[keep].argmax(1), clf.classes)
        m["ece"] = expected_calibration_error(probs[keep], y)
        return m

    everything = list(range(len(recs)))
    result = score(everything) or {"accuracy": float("nan"), "confusion": [[0] * len(clf.classes)] * len(clf.classes)}
    result["unknown_label_recordings"] = sum(l not in clf.classes for l in labels)
    result["signal_model"] = prov.get("signal_model")
    if any(seen):
        never = score([i for i in everything if not seen[i]])
        met_ = score([i for i in everything if seen[i]])
        result["overlap"] = {"recordings_of_trained_materials": int(sum(seen)),
                             "materials": sorted(met),
                             "accuracy_never_seen": None if never is None else never["accuracy"],
                             "accuracy_trained_materials": None if met_ is None else met_["accuracy"]}
    return result, clf.classes


def _cross_validate(args: argparse.Namespace) -> tuple[dict, list[str]]:
    from app.commands.dataset import load_recordings
    from perception.evaluation import (cross_validate, known_material_splits, known_material_take_split,
                                       leave_one_material_out, unknown_material_folds)
    from perception.training import describe_recipe, recipe_seeds

    cfg = config_from_args(args)
    if args.label:
        cfg = dataclasses.replace(cfg, label=args.label)
    notes = []
    if args.protocol == "known" and cfg.val_split == "material":
        # every material is in training and test: validation is a share of the training takes
        cfg = dataclasses.replace(cfg, val_split="random")
        notes.append("known-material protocol: validation = a random share of the training recordings")
    ds = load_recordings(args.data, cfg.modalities)
    recs = ds.recordings
    recipe = describe_recipe(cfg, args.config)
    if not args.quiet:
        print(recipe, file=sys.stderr)
    if args.protocol == "unknown":
        splits = unknown_material_folds(recs, args.folds, seed=args.split_seed)
    elif args.protocol == "lomo":
        splits = leave_one_material_out(recs)
    elif args.test_takes:
        splits = [known_material_take_split(recs, args.test_takes)]
    else:
        splits = known_material_splits(recs, 1.0 / args.folds, seed=args.split_seed, repeats=args.repeats,
                                       label=cfg.label)
    seeds = recipe_seeds(cfg)
    result = cross_validate(recs, cfg, splits, seeds=seeds, progress=not args.quiet)
    result.pop("test_probabilities", None)
    result["recipe"] = recipe
    result["protocol"], result["label"], result["model"] = args.protocol, cfg.label, cfg.model
    if notes:
        result["notes"] = notes
    if not args.no_baselines and cfg.model not in BASELINES:
        from perception.training import compute_features
        feats = compute_features(recs, cfg.modalities, cfg.features)
        result["baselines"] = {}
        for name in BASELINES:
            b = cross_validate(recs, dataclasses.replace(cfg, model=name, model_params={}), splits, seeds=[0],
                               features=feats, progress=False)
            result["baselines"][name] = b["accuracy_mean"]
        if not args.no_signal_ceiling:
            from perception.evaluation import cross_validate_ceiling
            # the signal ceiling reads the raw signals (its own front end), not the config's features
            c = cross_validate_ceiling(recs, splits, cfg.modalities, cfg.label, progress=not args.quiet)
            result["baselines"][SIGNAL_CEILING] = c["accuracy"]
        best = max(result["baselines"], key=result["baselines"].get)
        result["best_baseline"] = best
        result["network_minus_best_baseline"] = result["accuracy_mean"] - result["baselines"][best]
    return result, result["classes"]


def _evaluate(args: argparse.Namespace) -> int:
    from perception.evaluation import plot_confusion

    out_dir = Path(args.out_dir)
    result, classes = _score_checkpoint(args) if args.checkpoint else _cross_validate(args)
    png = plot_confusion(result["confusion"], classes, out_dir / "confusion.png", f"{args.data}")
    result["confusion_png"] = str(png)
    write_text_atomically(out_dir / "metrics.json", json.dumps(result, indent=2), METRICS_JSON)
    short = ("recipe", "accuracy", "accuracy_mean", "accuracy_std", "ensemble_accuracy", "ece", "baselines", "best_baseline",
             "network_minus_best_baseline", "overlap", "signal_model", "notes", "confusion_png")
    print(json.dumps(result if args.json else {k: result[k] for k in result if k in short}, indent=2))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from perception.evaluation import PROTOCOLS
    from perception.training import LABELS
    parser = subparsers.add_parser("evaluate", help="cross-validate (or score a checkpoint): metrics JSON + confusion PNG",
                                   description=__doc__)
    add_config_arguments(parser)
    parser.add_argument("--checkpoint", type=input_of(TORCH_CHECKPOINT), help="score this trained model on --data instead of cross-validating")
    parser.add_argument("--mark-overlap", action="store_true",
                        help="--checkpoint: score recordings of materials the checkpoint was trained/validated on "
                             "(reported apart) instead of refusing them")
    parser.add_argument("--expect-signal-model", metavar="VERSION",
                        help="--checkpoint: refuse a checkpoint trained on another simulator signal model")
    parser.add_argument("--protocol", choices=PROTOCOLS, default="unknown",
                        help="unknown-material k-fold (paper), leave-one-material-out, or known-material")
    parser.add_argument("--label", choices=LABELS,
                        help="override the config's label (e.g. surface: one class per texture)")
    parser.add_argument("--test-takes", type=nonneg_int, nargs="+", metavar="K",
                        help="known: test on these take numbers (LMT108: 9 10), train on the others")
    parser.add_argument("--folds", type=int_at_least(2), default=5, help="k of the k-fold (default: %(default)s)")
    parser.add_argument("--split-seed", type=nonneg_int, default=0, help="seed of the material partition")
    parser.add_argument("--repeats", type=positive_int, default=1, help="known: random splits")
    parser.add_argument("--seeds", type=positive_int, help="training repeats with seeds seed..seed+N-1 (default: the config's)")
    parser.add_argument("--no-baselines", action="store_true", help="skip the classical baselines")
    parser.add_argument("--no-signal-ceiling", action="store_true",
                        help="skip the signal-ceiling baseline (classical signal features + gradient boosting)")
    parser.add_argument("--out-dir", type=output_dir({"metrics.json": METRICS_JSON, "confusion.png": PNG}), default="evaluation", help="metrics.json and confusion.png go here")
    parser.add_argument("--json", action="store_true", help="print all metrics")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=_evaluate)
