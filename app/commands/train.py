"""`curlbot train`: train MTCNN (or any registered model) on a dataset and save a checkpoint.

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


def config_from_args(args: argparse.Namespace):
    from perception.training import load_config

    return load_config(args.config, model=getattr(args, "model", None), modalities=args.modalities, seed=args.seed, epochs=args.epochs, lr=args.lr,
                       num_threads=args.threads)


def _train(args: argparse.Namespace) -> int:
    from app.commands.dataset import load_recordings
    from perception import distributed
    from perception.training import train

    cfg = config_from_args(args)
    ctx = distributed.init_from_env(None if args.backend == "auto" else args.backend)
    try:
        ds = load_recordings(args.data, cfg.modalities)
        clf = train(ds, cfg, checkpoint_path=args.out, resume=args.resume, init_from=args.init_from,
                    progress=not args.quiet, keep_training_state=not args.slim)
        distributed.barrier(ctx)  # no rank exits before rank 0 has written the checkpoint
    finally:
        distributed.shutdown()
    if not ctx.is_rank0:
        return 0
    summary = {"checkpoint": args.out, "classes": clf.classes, "modalities": clf.modalities,
               "epochs_run": clf.info["epochs_run"], "best_epoch": clf.info["best_epoch"],
               "n_fit": clf.info["n_fit"], "n_val": clf.info["n_val"], "temperature": clf.temperature,
               "val_ece_raw": clf.info.get("val_ece_raw"), "val_ece_calibrated": clf.info.get("val_ece_calibrated"),
               "last": clf.info["history"][-1] if clf.info["history"] else None,
               "signal_model": clf.provenance["signal_model"],
               "materials": {"fit": len(clf.provenance["fit"]), "validation": len(clf.provenance["validation"])}}
    if ctx.active:
        summary["distributed"] = {"world_size": ctx.world_size, "backend": ctx.backend}
    print(json.dumps(summary, indent=2))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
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
    parser.add_argument("--backend", choices=["auto", "gloo", "nccl"], default="auto",
                        help="process-group backend under torchrun (auto: nccl with CUDA, else gloo)")
    parser.set_defaults(func=_train)
