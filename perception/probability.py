"""Calibrated class probabilities: temperature scaling and expected calibration error.

The physics planner downstream acts on probabilities, not only on the top class, so the
softmax of a network trained to over-confidence is rescaled by one temperature T > 0 fitted on
validation logits (Guo et al., "On Calibration of Modern Neural Networks", ICML 2017). ECE is
the bin-weighted gap between confidence and accuracy (15 equal-width bins, as Guo et al.).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from reasoning.errors import ConfigError

__all__ = ["softmax", "fit_temperature", "reliability_bins", "expected_calibration_error", "nll"]


def softmax(logits: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """Row-wise softmax of logits / temperature."""
    if not temperature > 0:
        raise ConfigError(f"temperature {temperature}; expected > 0")
    z = np.asarray(logits, dtype=np.float64) / temperature
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def nll(logits: np.ndarray, labels: np.ndarray, temperature: float = 1.0) -> float:
    """Mean negative log-likelihood of the true labels."""
    p = softmax(logits, temperature)
    return float(-np.mean(np.log(np.clip(p[np.arange(len(labels)), labels], 1e-300, None))))


def fit_temperature(logits: np.ndarray, labels: np.ndarray, bounds: tuple[float, float] = (0.05, 20.0)) -> float:
    """Temperature minimising validation NLL (1-D bounded search over log T)."""
    logits = np.asarray(logits, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    if len(labels) == 0:
        return 1.0
    res = minimize_scalar(lambda lt: nll(logits, labels, float(np.exp(lt))),
                          bounds=(np.log(bounds[0]), np.log(bounds[1])), method="bounded")
    return float(np.exp(res.x))


def reliability_bins(probs: np.ndarray, labels: np.ndarray, n_bins: int = 15) -> list[dict]:
    """Per equal-width confidence bin (lo, hi]: its share of the recordings, mean confidence and
    accuracy (top class); empty bins are left out. ECE and the reliability plot read these."""
    probs = np.asarray(probs, dtype=np.float64)
    labels = np.asarray(labels)
    if len(labels) == 0:
        return []
    conf = probs.max(axis=1)
    correct = probs.argmax(axis=1) == labels
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (conf > lo) & (conf <= hi)
        if sel.any():
            out.append({"lo": float(lo), "hi": float(hi), "n": int(sel.sum()), "share": float(sel.mean()),
                        "confidence": float(conf[sel].mean()), "accuracy": float(correct[sel].mean())})
    return out


def expected_calibration_error(probs: np.ndarray, labels: np.ndarray, n_bins: int = 15) -> float:
    """ECE: sum over confidence bins of |accuracy - confidence| weighted by the bin's share."""
    return float(sum(b["share"] * abs(b["accuracy"] - b["confidence"]) for b in reliability_bins(probs, labels, n_bins)))
