"""Splits, cross-validation, metrics and confusion plots (seed 001, Sec. IV-A).

- `unknown_material_folds`: the paper's protocol: the materials of each category are split
  into k parts and fold f tests on part f of every category; a category with fewer materials
  than folds is used for training only (the paper's "Glasses" with 4 materials and 5 folds).
- `leave_one_material_out`: k = number of materials, one material per fold (the LMT108 bench).
- `known_material_splits`: random recording-level splits, stratified by label (the easy task);
  `known_material_take_split`: the same task split by take number (LMT108: takes 1-8 / 9-10).
- `cross_validate`: train on each split (validation drawn from the training materials only),
  predict the test recordings, repeat over seeds; pooled accuracy per seed and its mean/std.
- `cross_validate_ceiling`: the signal ceiling (`perception.models.signal_ceiling`) on the same
  splits, for `curlbot evaluate`'s baselines.
- Calibration on what a model has never seen (issue 22): `recalibrate` fits a temperature on
  held-out recordings (never the evaluation ones) and reports ECE before and after on the
  evaluation recordings; `network_logits` gives a trained classifier's logits before its
  temperature; `plot_reliability` draws reliability diagrams.

No recording of a test material reaches training, validation or normalisation statistics:
`assert_no_leak` checks that for a trained fold, and the tests exercise it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from perception.probability import expected_calibration_error, fit_temperature, nll, reliability_bins, softmax
from perception.recording import Recording
from perception.training import Classifier, TrainConfig, compute_features, labels_of, train_by_recipe
from reasoning.errors import ConfigError, CurlbotError

__all__ = [
    "PROTOCOLS",
    "Split",
    "LeakError",
    "unknown_material_folds",
    "leave_one_material_out",
    "known_material_splits",
    "known_material_take_split",
    "assert_no_leak",
    "classification_metrics",
    "save_figure",
    "plot_confusion",
    "cross_validate",
    "cross_validate_ceiling",
    "network_logits",
    "recalibrate",
    "plot_reliability",
]


#: Evaluation protocols (`curlbot evaluate --protocol`): unknown-material k-fold (the paper's,
#: `unknown_material_folds`), leave-one-material-out, known-material splits.
PROTOCOLS = ("unknown", "lomo", "known")


class LeakError(CurlbotError, AssertionError):
    """A test material reached training, validation or normalisation."""


@dataclass(frozen=True)
class Split:
    """Indices into a recording list; `test_materials` are unseen in training when unknown-material."""

    name: str
    train: tuple[int, ...]
    test: tuple[int, ...]
    test_materials: tuple[str, ...] = ()


def _materials_by_category(recordings: Sequence[Recording]) -> dict[str, list[str]]:
    out: dict[str, set[str]] = {}
    for r in recordings:
        if r.category is None:
            raise ConfigError(f"recording {r.name}: has no category; unknown-material splits need one")
        out.setdefault(str(r.category), set()).add(r.material)
    return {c: sorted(m) for c, m in sorted(out.items())}


def unknown_material_folds(recordings: Sequence[Recording], k: int = 5, seed: int = 0) -> list[Split]:
    """k folds over materials, per category (categories with < k materials: training only)."""
    if k < 2:
        raise ConfigError(f"k = {k} folds; expected >= 2")
    rng = np.random.default_rng(seed)
    parts: list[set[str]] = [set() for _ in range(k)]
    for cat, mats in _materials_by_category(recordings).items():
        if len(mats) < k:
            continue
        order = [mats[i] for i in rng.permutation(len(mats))]
        for f, chunk in enumerate(np.array_split(np.array(order, dtype=object), k)):
            parts[f].update(chunk.tolist())
    splits = []
    for f, test_m in enumerate(parts):
        test = tuple(i for i, r in enumerate(recordings) if r.material in test_m)
        train_ = tuple(i for i, r in enumerate(recordings) if r.material not in test_m)
        splits.append(Split(f"fold{f + 1}of{k}", train_, test, tuple(sorted(test_m))))
    return splits


def leave_one_material_out(recordings: Sequence[Recording]) -> list[Split]:
    """One fold per material: all its recordings (every patch/version) held out."""
    mats = sorted({r.material for r in recordings})
    return [Split(f"lomo:{m}", tuple(i for i, r in enumerate(recordings) if r.material != m),
                  tuple(i for i, r in enumerate(recordings) if r.material == m), (m,)) for m in mats]


def known_material_splits(recordings: Sequence[Recording], test_fraction: float = 0.2, seed: int = 0,
                          repeats: int = 1, label: str = "category") -> list[Split]:
    """Random recording-level splits stratified by label (materials are seen in training)."""
    if not 0 < test_fraction < 1:
        raise ConfigError(f"test_fraction {test_fraction}; expected in (0, 1)")
    labels = labels_of(recordings, label)
    out = []
    for rep in range(repeats):
        rng = np.random.default_rng(seed + rep)
        test: list[int] = []
        for lab in sorted(set(labels)):
            idx = [i for i, l in enumerate(labels) if l == lab]
            n = int(round(test_fraction * len(idx)))
            test += [idx[j] for j in rng.permutation(len(idx))[:n]]
        ts = set(test)
        out.append(Split(f"random{rep + 1}", tuple(i for i in range(len(recordings)) if i not in ts), tuple(sorted(ts))))
    return out


def known_material_take_split(recordings: Sequence[Recording], test_takes: Sequence[int] = (9, 10),
                              name: str = "takes") -> Split:
    """Known-material split by take number (`Recording.seed`, the LMT108 `train<k>`): every
    material on both sides, takes `test_takes` tested, the others trained on (the LMT108 README's
    protocol: takes 1-8 train, 9-10 test)."""
    missing = [r.name for r in recordings if r.seed is None]
    if missing:
        raise ConfigError(f"{len(missing)} recordings have no take number (e.g. {missing[:3]}); a take split needs one")
    test_takes = {int(t) for t in test_takes}
    test = tuple(i for i, r in enumerate(recordings) if int(r.seed) in test_takes)
    train_ = tuple(i for i, r in enumerate(recordings) if int(r.seed) not in test_takes)
    if not test or not train_:
        raise ConfigError(f"take split {sorted(test_takes)}: {len(train_)} training and {len(test)} test recordings; "
                          "expected both non-empty")
    return Split(f"{name}:{'+'.join(str(t) for t in sorted(test_takes))}", train_, test)


def assert_no_leak(recordings: Sequence[Recording], split: Split, clf: Classifier) -> None:
    """Raise `LeakError` if a test material is among the fitting or validation materials of `clf`.

    Applies to unknown-material splits (those naming `test_materials`); a known-material split
    (takes of every material on both sides) has none, and nothing to check."""
    if not split.test_materials:
        return  # a known-material split: its test materials are meant to be in training
    test_m = {recordings[i].material for i in split.test}
    for key in ("fit_materials", "val_materials"):
        bad = test_m & set(clf.info.get(key, []))
        if bad:
            raise LeakError(f"split {split.name}: test materials {sorted(bad)} reached {key.split('_')[0]}")


def classification_metrics(y_true: Sequence[int], y_pred: Sequence[int], classes: Sequence[str]) -> dict:
    """Accuracy, balanced accuracy, per-class recall and the confusion matrix (rows = truth)."""
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    n = len(classes)
    cm = np.zeros((n, n), dtype=int)
    for t, p in zip(y_true, y_pred):
        cm[t, p] += 1
    support = cm.sum(1)
    recall = {c: (float(cm[i, i] / support[i]) if support[i] else None) for i, c in enumerate(classes)}
    present = [v for v in recall.values() if v is not None]
    return {"accuracy": float(np.mean(y_true == y_pred)) if len(y_true) else float("nan"),
            "balanced_accuracy": float(np.mean(present)) if present else float("nan"),
            "recall": recall, "confusion": cm.tolist(), "classes": list(classes), "n": int(len(y_true))}


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Lay out, write atomically (parents made) and close a matplotlib figure; the PNG's path."""
    import matplotlib.pyplot as plt

    from perception.atomic import save_figure_png

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        return save_figure_png(fig, path, dpi=dpi)      # atomic; refused over a file that is not a PNG
    finally:
        plt.close(fig)


def plot_confusion(confusion: Sequence[Sequence[int]], classes: Sequence[str], path: str | Path,
                   title: str = "") -> Path:
    """Row-normalised confusion matrix as a PNG (matplotlib, Agg)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cm = np.asarray(confusion, dtype=float)
    rows = cm.sum(1, keepdims=True)
    norm = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
    fig, ax = plt.subplots(figsize=(1.0 + 0.7 * len(classes), 1.0 + 0.6 * len(classes)))
    ax.imshow(norm, vmin=0, vmax=1, cmap="Blues")
    for i in range(len(classes)):
        for j in range(len(classes)):
            if cm[i, j]:
                ax.text(j, i, f"{int(cm[i, j])}", ha="center", va="center",
                        color="white" if norm[i, j] > 0.5 else "black", fontsize=8)
    ax.set_xticks(range(len(classes)), classes, rotation=45, ha="right")
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    return save_figure(fig, path)


def cross_validate(recordings: Sequence[Recording], config: TrainConfig, splits: Sequence[Split],
                   seeds: Sequence[int] = (0,), features: Sequence[dict] | None = None,
                   progress: bool = True, check_leak: bool = True, refit: bool | None = None,
                   init_from: str | Path | None = None, normaliser_from: str = "pretrained") -> dict:
    """Train and test on every split for every seed; pooled metrics per seed, mean/std over seeds.

    Classes are the labels of all recordings (so a fold whose test category is absent from its
    training set still scores against the full label set). With `refit`, after early stopping
    on the validation materials the model is retrained on all training recordings for the
    chosen number of epochs (keeping the validated temperature). `init_from` fine-tunes every
    fold from one pretrained checkpoint (`normaliser_from` "data": normalisation refitted on
    the fold's fitting recordings). `test_probabilities[seed][i]` holds each test recording's
    probabilities.
    """
    recordings = list(recordings)
    labels = labels_of(recordings, config.label)
    classes = sorted(set(labels))
    y = np.array([classes.index(l) for l in labels])
    if features is None:
        features = compute_features(recordings, config.modalities, config.features, progress)
    per_seed = []
    conf_total = np.zeros((len(classes), len(classes)), dtype=int)
    jobs = [(s, sp) for s in seeds for sp in splits]
    bar = tqdm(jobs, desc="cross-validation", disable=not progress)
    preds: dict[int, dict[int, np.ndarray]] = {s: {} for s in seeds}
    fold_log = []
    for seed, sp in bar:
        cfg = dataclasses.replace(config, seed=int(seed), refit=config.refit if refit is None else bool(refit))
        clf = train_by_recipe(recordings, cfg, sp.train, features=features, classes=classes, progress=progress,
                              init_from=init_from, normaliser_from=normaliser_from)
        if check_leak:
            assert_no_leak(recordings, sp, clf)
        p = clf.predict_proba_features([features[i] for i in sp.test])
        for i, row in zip(sp.test, p):
            preds[seed][i] = row
        acc = float(np.mean(p.argmax(1) == y[list(sp.test)]))
        fold_log.append({"seed": int(seed), "split": sp.name, "accuracy": acc, "epochs": clf.info["epochs_run"],
                         "best_epoch": clf.info["best_epoch"], "temperature": clf.temperature})
        bar.set_postfix(split=sp.name, acc=f"{acc:.2f}")
    for seed in seeds:
        idx = sorted(preds[seed])
        P = np.stack([preds[seed][i] for i in idx])
        m = classification_metrics(y[idx], P.argmax(1), classes)
        m["ece"] = expected_calibration_error(P, y[idx])
        conf_total += np.asarray(m["confusion"])
        per_seed.append({"seed": int(seed), **{k: m[k] for k in ("accuracy", "balanced_accuracy", "ece", "n")}})
    accs = np.array([s["accuracy"] for s in per_seed])
    # ensemble: average the seeds' probabilities per test recording
    idx = sorted(preds[seeds[0]])
    P_ens = np.mean([np.stack([preds[s][i] for i in idx]) for s in seeds], axis=0)
    ens = classification_metrics(y[idx], P_ens.argmax(1), classes)
    return {
        "accuracy_mean": float(accs.mean()), "accuracy_std": float(accs.std()),
        "per_seed": per_seed, "ensemble_accuracy": ens["accuracy"],
        "confusion": conf_total.tolist(), "classes": classes, "folds": fold_log,
        "test_probabilities": {int(s): {int(i): [float(v) for v in row] for i, row in preds[s].items()} for s in seeds},
    }


def cross_validate_ceiling(recordings: Sequence[Recording], splits: Sequence[Split], modalities: Sequence[str],
                           label: str = "category", progress: bool = False) -> dict:
    """The signal ceiling (signal features + gradient boosting) fitted on each split's training
    recordings and scored on its test recordings; pooled like `cross_validate` (one seed).
    Features are computed once per recording from its signals alone."""
    from perception.models.signal_ceiling import SignalCeiling, feature_matrix

    recordings = list(recordings)
    labels = labels_of(recordings, label)
    classes = sorted(set(labels))
    y = np.array([classes.index(l) for l in labels])
    X = feature_matrix(recordings, modalities)
    P = np.zeros((len(recordings), len(classes)))
    tested: list[int] = []
    for sp in tqdm(splits, desc="signal ceiling", disable=not progress):
        train_ = list(sp.train)
        model = SignalCeiling(modalities).fit([recordings[i] for i in train_], [labels[i] for i in train_],
                                              features=X[train_])
        cols = [classes.index(c) for c in model.classes]
        P[np.ix_(list(sp.test), cols)] = model.predict_proba(features=X[list(sp.test)])
        tested += list(sp.test)
    idx = sorted(set(tested))
    m = classification_metrics(y[idx], P[idx].argmax(1), classes)
    m["ece"] = expected_calibration_error(P[idx], y[idx])
    return m


def network_logits(clf: Classifier, recordings: Sequence[Recording]) -> np.ndarray:
    """A trained classifier's logits (n, classes) before its temperature."""
    clf.check_recordings(recordings)
    return clf.logits_from_features(compute_features(recordings, clf.modalities, clf.config.features))


def recalibrate(heldout_logits: np.ndarray, heldout_labels: Sequence[int], eval_logits: np.ndarray,
                eval_labels: Sequence[int], temperature: float = 1.0, n_bins: int = 15) -> dict:
    """Temperature scaling refitted on held-out recordings, judged on evaluation recordings.

    `heldout_*`: logits (before any temperature) and label indices of recordings of materials
    that are in neither the training nor the evaluation set (the recalibration set);
    `eval_*`: the evaluation recordings; `temperature`: the model's current one. Returns the new
    temperature and ECE (`n_bins` bins) / NLL on the evaluation recordings before and after;
    the model itself is not changed (set `clf.temperature` to apply it). Accuracy does not move:
    a temperature keeps every argmax.
    """
    hl, hy = np.asarray(heldout_logits, dtype=np.float64), np.asarray(heldout_labels, dtype=np.int64)
    el, ey = np.asarray(eval_logits, dtype=np.float64), np.asarray(eval_labels, dtype=np.int64)
    if len(hy) == 0:
        raise ConfigError("recalibration needs held-out recordings; got none")
    t_new = fit_temperature(hl, hy)
    before, after = softmax(el, temperature), softmax(el, t_new)
    return {"temperature_before": float(temperature), "temperature_after": t_new, "heldout_n": int(len(hy)),
            "ece_before": expected_calibration_error(before, ey, n_bins),
            "ece_after": expected_calibration_error(after, ey, n_bins),
            "nll_before": nll(el, ey, temperature), "nll_after": nll(el, ey, t_new),
            "mean_confidence_before": float(before.max(1).mean()), "mean_confidence_after": float(after.max(1).mean())}


def plot_reliability(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: str | Path, title: str = "",
                     n_bins: int = 15) -> Path:
    """Reliability diagram (accuracy against confidence per bin, the diagonal is perfect
    calibration) of each `name -> (probabilities, label indices)`, ECE in the legend; a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 4.6))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfectly calibrated")
    for name, (probs, labels) in curves.items():
        bins = reliability_bins(probs, labels, n_bins)
        ece = expected_calibration_error(probs, labels, n_bins)
        ax.plot([b["confidence"] for b in bins], [b["accuracy"] for b in bins], marker="o", ms=3,
                label=f"{name} (ECE {ece:.3f})")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("confidence (top class)")
    ax.set_ylabel("accuracy in the bin")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    return save_figure(fig, path)
