"""`curlbot classify`: one recording in (a WAV file, or one entry of an HDF5 dataset), ranked
material classes with calibrated probabilities out."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.argtypes import input_of, nonneg_int, positive_int
from perception.atomic import HDF5_DATASET, TORCH_CHECKPOINT, WAV, any_of
from reasoning.errors import ConfigError


def _classify(args: argparse.Namespace) -> int:
    from perception.dataset import read_dataset
    from perception.importers import read_wav
    from perception.recording import MODALITIES, Recording, Signal
    from perception.training import Classifier

    clf = Classifier.load(args.checkpoint)
    p = Path(args.input)
    if p.suffix.lower() == ".wav":
        if clf.modalities != [args.modality]:
            raise ConfigError(f"the model uses modalities {clf.modalities}; a WAV gives only {args.modality!r}")
        data, rate = read_wav(p)
        rec = Recording({args.modality: Signal(data, rate, MODALITIES.get(args.modality, ""))}, surface=p.stem,
                        source=f"wav:{p.name}")
    elif p.suffix.lower() in (".h5", ".hdf5"):
        ds = read_dataset(p, modalities=clf.modalities)
        if not 0 <= args.index < len(ds):
            raise ConfigError(f"--index {args.index}; the dataset has {len(ds)} recordings (0..{len(ds) - 1})")
        rec = ds.recordings[args.index]
    else:
        raise ConfigError(f"input {args.input!r}: expected a .wav file or an .h5 dataset")
    ranked = clf.rank(rec)[: args.top]
    if args.json:
        print(json.dumps({"recording": rec.name, "classes": [{"class": c, "probability": q} for c, q in ranked]},
                         indent=2))
    else:
        print(f"{rec.name}:")
        for c, q in ranked:
            print(f"  {c:<16} {q:6.1%}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("classify", help="ranked material classes with probabilities for one recording",
                                   description=__doc__)
    parser.add_argument("input", type=input_of(any_of(WAV, HDF5_DATASET)), help="a .wav file or an .h5 dataset")
    parser.add_argument("--checkpoint", type=input_of(TORCH_CHECKPOINT), required=True, help="trained model (curlbot train)")
    parser.add_argument("--index", type=nonneg_int, default=0, help="recording index in an .h5 dataset")
    parser.add_argument("--modality", default="sound", help="modality of a WAV input (default: %(default)s)")
    parser.add_argument("--top", type=positive_int, default=10, help="how many classes to print")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=_classify)
