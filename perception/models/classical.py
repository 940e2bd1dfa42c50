"""Classical baselines: per-modality feature statistics + nearest centroid, k-NN or logistic regression.

The one-screen classifier a user will hold the network against (issue 17). Each recording
becomes one vector: per modality, the mean and the standard deviation over frames of each
feature channel (MFCCs or log mel bands, whatever the config's `[features]` say), z-scored with
the fitting recordings' statistics. Then

- `mfcc-stats-centroid`: the nearest class centroid (Euclidean, in z-space);
- `mfcc-stats-knn`: the k nearest fitting recordings vote (`k`, default 1);
- `mfcc-stats-logreg`: multinomial logistic regression, L2 penalty `l2` on the weights,
  every class weighing the same in the loss (a held-out material's class has fewer training
  recordings under leave-one-material-out), fitted to convergence by L-BFGS.

They are registry models on the project's one trainer (`curlbot train|evaluate --model NAME`)
and so run on the same folds, features and normalisation as the network. They have no epochs:
the trainer calls `fit` instead of its gradient loop (`closed_form = True`), on whole
recordings, without augmentation. `recording_statistics`, `fit_classical` and
`ClassicalModel.predict` serve code that holds plain arrays (the benches' separability checks).
All torch, float64, deterministic.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
import torch.nn as nn

from perception.models import register
from reasoning.errors import ConfigError

__all__ = ["METHODS", "recording_statistics", "statistics_of", "ClassicalModel", "FittedClassical", "fit_classical",
           "build_classical"]

#: registry name -> method
METHODS = {"mfcc-stats-centroid": "centroid", "mfcc-stats-knn": "knn", "mfcc-stats-logreg": "logreg"}


def recording_statistics(x: dict[str, torch.Tensor], modalities: Sequence[str],
                         lengths: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
    """(batch, 2 x channels x modalities): per modality, mean then std over (valid) frames.

    `x[m]`: (batch, frames, channels) or (frames, channels) for one recording; `lengths[m]`:
    the valid frames of each padded row. The std is the population std (ddof 0).
    """
    parts = []
    for m in modalities:
        v = x[m].to(torch.float64)
        if v.dim() == 2:
            v = v.unsqueeze(0)
        if lengths is not None and m in lengths:
            mask = (torch.arange(v.shape[1])[None, :] < lengths[m][:, None]).to(v.dtype)[..., None]
            n = mask.sum(1).clamp_min(1)
            mean = (v * mask).sum(1) / n
            var = (((v - mean[:, None]) ** 2) * mask).sum(1) / n
        else:
            mean, var = v.mean(1), v.var(1, unbiased=False)
        parts += [mean, var.clamp_min(0).sqrt()]
    return torch.cat(parts, dim=1)


class ClassicalModel(nn.Module):
    """Statistics -> z-score -> centroid / k-NN / logistic regression; logits (batch, classes).

    Logits: centroid -0.5 x the squared distance divided by the dimension (so they stay O(1)),
    -inf for a class without fitting recordings; k-NN the log of the (smoothed) vote share;
    logistic regression its linear scores.
    """

    closed_form = True

    def __init__(self, modalities: Sequence[str], n_classes: int, method: str = "centroid", k: int = 1,
                 l2: float = 1e-2, max_iter: int = 500, zscore: bool = True):
        super().__init__()
        if method not in ("centroid", "knn", "logreg"):
            raise ConfigError(f"classical method {method!r}; expected 'centroid', 'knn' or 'logreg'")
        if int(k) < 1 or not float(l2) >= 0:
            raise ConfigError(f"k = {k} / l2 = {l2}; expected k >= 1 and l2 >= 0")
        self.modalities, self.n_classes, self.method = list(modalities), int(n_classes), method
        self.k, self.l2, self.max_iter, self.zscore = int(k), float(l2), int(max_iter), bool(zscore)
        for name in ("mu", "sd", "centroids", "train_z", "train_y", "weight", "bias"):
            self.register_buffer(name, torch.zeros(0, dtype=torch.float64 if name != "train_y" else torch.long))
        # a parameter so that the trainer's code that asks for the device keeps working
        self._anchor = nn.Parameter(torch.zeros(1), requires_grad=False)

    # the buffers' shapes depend on the data: loading a fitted model resizes them first
    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        for name, buf in list(self._buffers.items()):
            key = prefix + name
            if key in state_dict and buf is not None and buf.shape != state_dict[key].shape:
                self._buffers[name] = torch.empty_like(state_dict[key])
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def fit_arrays(self, X: torch.Tensor, y: torch.Tensor, n_classes: int | None = None) -> "ClassicalModel":
        """Fit on statistics vectors X (n, d) with labels y (n,) in [0, n_classes)."""
        X = torch.as_tensor(X, dtype=torch.float64)
        y = torch.as_tensor(y, dtype=torch.long)
        if n_classes is not None:
            self.n_classes = int(n_classes)
        if len(X) == 0:
            raise ConfigError("classical baseline: 0 fitting recordings")
        if self.zscore:
            self.mu, sd = X.mean(0), X.std(0, unbiased=False)
            self.sd = sd + 1e-12  # a constant channel z-scores to 0
        else:  # the caller standardised already (e.g. with statistics of a larger set)
            self.mu, self.sd = torch.zeros(X.shape[1], dtype=torch.float64), torch.ones(X.shape[1], dtype=torch.float64)
        Z = (X - self.mu) / self.sd
        C = self.n_classes
        present = torch.zeros(C, dtype=torch.bool)
        present[y.unique()] = True
        if self.method == "centroid":
            cents = torch.full((C, Z.shape[1]), float("nan"), dtype=torch.float64)
            for c in torch.nonzero(present).flatten().tolist():
                cents[c] = Z[y == c].mean(0)
            self.centroids = cents
        elif self.method == "knn":
            self.train_z, self.train_y = Z, y
        else:
            self._fit_logreg(Z, y, present)
        return self

    def _fit_logreg(self, Z: torch.Tensor, y: torch.Tensor, present: torch.Tensor) -> None:
        C, d = self.n_classes, Z.shape[1]
        counts = torch.bincount(y, minlength=C).to(torch.float64)
        w_class = torch.where(counts > 0, 1.0 / counts.clamp_min(1), torch.zeros_like(counts))
        w = w_class[y] / w_class[y].sum()
        W = torch.zeros(d, C, dtype=torch.float64, requires_grad=True)
        b = torch.zeros(C, dtype=torch.float64, requires_grad=True)
        opt = torch.optim.LBFGS([W, b], lr=1.0, max_iter=self.max_iter, tolerance_grad=1e-9,
                                tolerance_change=1e-12, history_size=20, line_search_fn="strong_wolfe")
        absent = torch.where(present, 0.0, float("-inf")).to(torch.float64)

        def closure():
            opt.zero_grad()
            logits = Z @ W + b + absent
            loss = -(w * torch.log_softmax(logits, 1)[torch.arange(len(y)), y]).sum() + 0.5 * self.l2 * (W ** 2).sum()
            loss.backward()
            return loss

        opt.step(closure)
        self.weight, self.bias = W.detach(), (b.detach() + absent)

    def fit(self, xs: Sequence[dict[str, torch.Tensor]], y: torch.Tensor, n_classes: int | None = None) -> "ClassicalModel":
        """Fit on whole recordings' (normalised) features: the trainer's entry point."""
        X = torch.cat([recording_statistics(x, self.modalities) for x in xs])
        return self.fit_arrays(X, y, n_classes)

    def scores(self, X: torch.Tensor) -> torch.Tensor:
        """Logits (n, classes) of statistics vectors X (n, d)."""
        if self.mu.numel() == 0:
            raise ConfigError("classical baseline used before it was fitted")
        Z = (torch.as_tensor(X, dtype=torch.float64) - self.mu) / self.sd
        if self.method == "centroid":
            d2 = ((Z[:, None, :] - self.centroids[None]) ** 2).sum(-1) / Z.shape[1]
            return torch.nan_to_num(-0.5 * d2, nan=float("-inf"))
        if self.method == "knn":
            d2 = ((Z[:, None, :] - self.train_z[None]) ** 2).sum(-1)
            k = min(self.k, self.train_z.shape[0])
            # stable order: ties go to the earlier fitting recording (as numpy's argmin)
            idx = torch.sort(d2, dim=1, stable=True).indices[:, :k]
            votes = torch.zeros(len(Z), self.n_classes, dtype=torch.float64)
            votes.scatter_add_(1, self.train_y[idx], torch.ones(idx.shape, dtype=torch.float64))
            return torch.log((votes + 0.1) / (k + 0.1 * self.n_classes))
        return Z @ self.weight + self.bias

    def predict(self, X) -> np.ndarray:
        """Class index per statistics vector."""
        return self.scores(torch.as_tensor(np.asarray(X), dtype=torch.float64)).argmax(1).numpy()

    def forward(self, x: dict[str, torch.Tensor], lengths: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        return self.scores(recording_statistics(x, self.modalities, lengths)).to(torch.float32)


def fit_classical(method: str, X, labels: Sequence, zscore: bool = True, **params) -> "FittedClassical":
    """A model fitted on plain arrays: X (n, d) statistics, `labels` one hashable per row.

    `zscore` False: X is used as given (already standardised). `params`: k, l2, max_iter.
    """
    classes = sorted(set(labels), key=str)
    index = {c: i for i, c in enumerate(classes)}
    y = torch.as_tensor([index[l] for l in labels])
    model = ClassicalModel([], len(classes), method=method, zscore=zscore, **params)
    return FittedClassical(model.fit_arrays(torch.as_tensor(np.asarray(X, dtype=np.float64)), y), classes)


class FittedClassical:
    """A `ClassicalModel` with its label names: `predict` returns labels, `accuracy` a share."""

    def __init__(self, model: ClassicalModel, classes: list):
        self.model, self.classes = model, classes

    def predict(self, X) -> np.ndarray:
        return np.asarray(self.classes, dtype=object)[self.model.predict(X)]

    def accuracy(self, X, labels: Sequence) -> float:
        return float(np.mean(self.predict(X) == np.asarray(labels, dtype=object)))


def statistics_of(signal, rate_hz: float, features=None) -> np.ndarray:
    """The baselines' vector of one 1-D signal: mean and std over frames of its features
    (default: 24 MFCCs, nfft 1024, psf framing), computed in float64."""
    from perception.features import FeatureConfig, extract
    fc = features if features is not None else FeatureConfig(kind="mfcc", numcep=24, nfft=1024, framing="paper")
    f = extract(np.asarray(signal, dtype=np.float64), rate_hz, fc, dtype=torch.float64)
    return recording_statistics({"x": f}, ["x"])[0].numpy()


def build_classical(method: str):
    def builder(modalities, in_dims, n_classes, k: int = 1, l2: float = 1e-2, max_iter: int = 500, **network_params):
        # a config's network widths (`curlbot evaluate --config default --model mfcc-stats-knn`) do not apply
        return ClassicalModel(modalities, n_classes, method=method, k=k, l2=l2, max_iter=max_iter)
    return builder


for _name, _method in METHODS.items():
    register(_name)(build_classical(_method))
