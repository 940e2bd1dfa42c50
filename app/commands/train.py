"""`curlbot train`: train MTCNN (or any registered model) on a dataset and save a checkpoint.

The recipe is the config's (default: perception/configs/default.toml): validation materials
drawn from the data, early stopping and the temperature on them, then (refit = true) a refit on
every recording for the chosen epochs; `--no-refit` keeps the early-stopped model (and a
checkpoint `--resume` can extend). Every modality the data holds is used unless `--modalities`
names some; the command prints the recipe it used, and one warning line for each thing the
data does not allow (no validation materials: no early stopping, no calibration).

Several processes, one run: `torchrun --nproc_per_node N -m app.cli train ...` (or
`python -m torch.distributed.run ...`) trains data-parallel (DistributedDataParallel; NCCL with one
GPU per process, gloo on CPU); rank 0 alone validates, writes the checkpoint and prints.
"""

from __future__ import annotations

import argparse
import json

from app.argtypes import input_of, nonneg_int, output_file, positive_float, positive_int
from perception.atomic import HDF5_DATASET, TORCH_CHECKPOINT


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=input_of(HDF5_DATASET, folder="a folder of LMT108 WAV files"), required=True, help="HDF5 dataset or folder of LMT108 WAVs")
    parser.add_argument("--config", default="default", help="config name in perception/configs or a .toml path")
    parser.add_argument("--modalities", nargs="+", help="override the config's modalities")
    from perception.models import available
    parser.add_argument("--model", choices=available(), metavar="NAME",
                        help="override the config's model: " + ", ".join(available()))
    parser.add_argument("--seed", type=nonneg_int, help="override the config's seed")
    parser.add_argument("--epochs", type=positive_int, help="override the config's epochs")
    parser.add_argument("--lr", type=positive_float, help="override the config's learning rate")
    parser.add_argument("--threads", type=positive_int, help="torch threads")
    parser.add_argument("--refit", action=argparse.BooleanOptionalAction, default=None,
                        help="after early stopping, retrain on all training recordings for the chosen epochs "
                             "(default: as the config's recipe says; the default config refits)")


def config_from_args(args: argparse.Namespace):
    from perception.training import load_config

    return load_config(args.config, model=getattr(args, "model", None), modalities=args.modalities, seed=args.seed,
                       epochs=args.epochs, lr=args.lr, num_threads=args.threads, refit=getattr(args, "refit", None),
                       seeds=getattr(args, "seeds", None))


def _plan(ds, cfg, modalities_given: bool):
    """The recipe this data allows: every modality the data holds unless --modalities names them,
    and one warning line for each thing the recipe cannot do on it."""
    import dataclasses

    import numpy as np

    from perception.training import split_validation

    if not modalities_given:
        cfg = dataclasses.replace(cfg, modalities=list(ds.modalities))
    warnings = []
    _, val = split_validation(ds.recordings, range(len(ds.recordings)), cfg, np.random.default_rng(cfg.seed))
    if not val:
        why = ("val_fraction is 0" if cfg.val_fraction <= 0 else
               "no category has 2 or more materials" if cfg.val_split == "material" else "no recordings to spare")
        warnings.append(f"warning: no validation recordings ({why}): no early stopping, training runs all "
                        f"{cfg.epochs} epochs of the config's ceiling (--epochs N to choose)")
        warnings.append("warning: no validation recordings: no calibration, the temperature stays 1.0 "
                        "(probabilities uncalibrated)")
        if cfg.refit:
            warnings.append("warning: no validation recordings: no refit (no epoch was chosen to replay); "
                            "the model is the one trained on all recordings")
    return cfg, warnings


def _train(args: argparse.Namespace) -> int:
    import sys

    from app.commands.dataset import load_recordings
    from perception import distributed
    from perception.training import describe_recipe, train_by_recipe

    cfg = config_from_args(args)
    ctx = distributed.init_from_env(None if args.backend == "auto" else args.backend)
    try:
        ds = load_recordings(args.data, cfg.modalities if args.modalities else None)
        cfg, warnings = _plan(ds, cfg, bool(args.modalities))
        recipe = describe_recipe(cfg, args.config, evaluation=False)
        if ctx.is_rank0:
            print(recipe, file=sys.stderr)
            for w in warnings:
                print(w, file=sys.stderr)
        clf = train_by_recipe(ds, cfg, checkpoint_path=args.out, resume=args.resume, init_from=args.init_from,
                              progress=not args.quiet, keep_training_state=not args.slim)
        distributed.barrier(ctx)  # no rank exits before rank 0 has written the checkpoint
    finally:
        distributed.shutdown()
    if not ctx.is_rank0:
        return 0
    summary = {"recipe": recipe, "warnings": warnings, "refit": clf.info["refit"],
               "checkpoint": args.out, "classes": clf.classes, "modalities": clf.modalities,
               "epochs_run": clf.info["epochs_run"], "best_epoch": clf.info["best_epoch"],
               "n_fit": clf.info["n_fit"], "n_val": clf.info["n_val"],
               "n_val_selected_on": clf.info.get("validation_run", {}).get("n_val", clf.info["n_val"]), "temperature": clf.temperature,
               "val_ece_raw": clf.info.get("val_ece_raw"), "val_ece_calibrated": clf.info.get("val_ece_calibrated"),
               "last": clf.info["history"][-1] if clf.info["history"] else None,
               "signal_model": clf.provenance["signal_model"],
               "materials": {"fit": len(clf.provenance["fit"]), "validation": len(clf.provenance["validation"])}}
    if ctx.active:
        summary["distributed"] = {"world_size": ctx.world_size, "backend": ctx.backend}
    print(json.dumps(summary, indent=2))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from perception.distributed import BACKENDS
    parser = subparsers.add_parser("train", help="train the material classifier and save a checkpoint",
                                   description=__doc__)
    add_config_arguments(parser)
    parser.add_argument("--out", type=output_file(TORCH_CHECKPOINT), default="model.pt", help="checkpoint path (saved every epoch; default: %(default)s)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run from --out")
    parser.add_argument("--slim", action="store_true",
                        help="final checkpoint without the optimizer/resume state (to ship a model; "
                             "it can be fine-tuned with --init-from but not resumed)")
    parser.add_argument("--init-from", type=input_of(TORCH_CHECKPOINT), help="fine-tune from this pretrained checkpoint")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--backend", choices=("auto", *BACKENDS), default="auto",
                        help="process-group backend under torchrun (auto: nccl with CUDA, else gloo)")
    parser.set_defaults(func=_train)
