"""A belief over the surface's friction and its Bayes update from an observed slide
(the surface-aware slide task of issue 8; seed 001, Sec. V-A, Eq. 17).

The belief is a discrete distribution on a fine grid of mu values, so any prior (a mixture of
the class Gaussians, a single class, a flat prior) is updated exactly, without conjugacy tricks:
after a slide released at v_r that travelled d_obs, each mu is weighted by the likelihood of
d_obs under d(mu) = v_r^2 / (2 mu g), with Gaussian noise of `sigma_m` (measurement plus
execution noise; `slide_sigma_m` builds it from the noise model's parts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reasoning.errors import ConfigError
from reasoning.physics import G_MPS2

__all__ = ["MU_GRID", "FrictionBelief", "slide_sigma_m"]

#: The default support of the belief [-]: far wider than any class range.
MU_GRID = np.linspace(0.02, 1.5, 2961)


def slide_sigma_m(distance_m: float, speed_rel_sigma: float = 0.0,
                  measurement_sigma_m: float = 0.002) -> float:
    """Standard deviation [m] of an observed slide distance: a relative speed error s_v makes
    d ~ v^2 err by 2 s_v d; the measurement of the stop adds its own."""
    return math.hypot(2.0 * speed_rel_sigma * distance_m, measurement_sigma_m)


@dataclass(frozen=True)
class FrictionBelief:
    """Weights [-] (summing to 1) over `mu` grid points [-]."""

    mu: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        mu, w = np.asarray(self.mu, dtype=float), np.asarray(self.weights, dtype=float)
        if mu.ndim != 1 or mu.shape != w.shape or mu.size < 2:
            raise ConfigError(f"FrictionBelief: mu {mu.shape} and weights {w.shape} must be "
                              "equal-length 1-D arrays")
        if np.any(mu <= 0) or np.any(np.diff(mu) <= 0):
            raise ConfigError("FrictionBelief: mu grid must be positive and increasing")
        if np.any(w < 0) or not np.isfinite(w).all() or w.sum() <= 0:
            raise ConfigError("FrictionBelief: weights must be finite, >= 0, not all zero")
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "weights", w / w.sum())

    @classmethod
    def gaussian_mixture(cls, weights, means, spreads, grid: np.ndarray = MU_GRID
                         ) -> "FrictionBelief":
        """A mixture of Gaussians N(mean_i, spread_i) on the grid (truncated to mu > 0)."""
        w = np.asarray(weights, dtype=float)[:, None]
        m = np.asarray(means, dtype=float)[:, None]
        s = np.asarray(spreads, dtype=float)[:, None]
        dens = w / s * np.exp(-0.5 * ((grid[None, :] - m) / s) ** 2)
        return cls(grid, dens.sum(axis=0))

    @classmethod
    def point(cls, mu: float, spread: float = 1e-3, grid: np.ndarray = MU_GRID) -> "FrictionBelief":
        """An (almost) certain belief: one narrow Gaussian."""
        return cls.gaussian_mixture([1.0], [mu], [spread], grid)

    @property
    def mean(self) -> float:
        return float(np.sum(self.mu * self.weights))

    @property
    def std(self) -> float:
        return float(np.sqrt(np.sum(self.weights * (self.mu - self.mean) ** 2)))

    def quantile(self, q) -> np.ndarray:
        cdf = np.cumsum(self.weights)
        return np.interp(q, cdf, self.mu)

    @property
    def median(self) -> float:
        return float(self.quantile(0.5))

    def interval(self, level: float = 0.9) -> tuple[float, float]:
        """The central `level` interval of mu [-] (e.g. 0.9: the 5 % and 95 % quantiles)."""
        if not 0.0 < level < 1.0:
            raise ConfigError(f"interval level {level}; expected 0 < level < 1")
        lo, hi = self.quantile([(1.0 - level) / 2.0, (1.0 + level) / 2.0])
        return float(lo), float(hi)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n friction samples (inverse CDF, linear between grid points)."""
        return self.quantile(rng.uniform(0.0, 1.0, size=n))

    def update_slide(self, v_r_mps: float, observed_distance_m: float, sigma_m: float,
                     model_bias_m: float = 0.0) -> "FrictionBelief":
        """Posterior after a block released at `v_r_mps` slid `observed_distance_m`.

        Args:
            v_r_mps: release speed [m/s] (the planned one: its error is in `sigma_m`).
            observed_distance_m: measured slide from the release point to the stop [m].
            sigma_m: standard deviation of that distance given mu [m].
            model_bias_m: known simulator-minus-analytic distance offset [m], if measured.
        """
        if not (v_r_mps > 0 and observed_distance_m >= 0 and sigma_m > 0):
            raise ConfigError(f"update_slide: v_r = {v_r_mps} m/s must be > 0, distance = "
                              f"{observed_distance_m} m >= 0, sigma = {sigma_m} m > 0")
        d_pred = v_r_mps ** 2 / (2.0 * self.mu * G_MPS2) + model_bias_m
        loglik = -0.5 * ((observed_distance_m - d_pred) / sigma_m) ** 2
        with np.errstate(divide="ignore"):
            logpost = np.log(self.weights) + loglik     # log space: no underflow of the tails
        if not np.isfinite(logpost.max()):
            raise ConfigError(f"update_slide: the observation {observed_distance_m} m is "
                              "impossible under the prior (zero posterior mass)")
        w = np.exp(logpost - logpost.max())
        if w.sum() <= 0 or not np.isfinite(w).all():
            raise ConfigError(f"update_slide: the observation {observed_distance_m} m is "
                              "impossible under the prior (zero posterior mass)")
        return FrictionBelief(self.mu, w)
