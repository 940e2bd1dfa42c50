"""Synthetic recordings shared by the tests: each category is a tone in noise (and, optionally, a
friction trace with a category-specific level and ripple), so a tiny network can learn them."""

import numpy as np

from perception.recording import Recording, Signal

SOUND_RATE_HZ = 8000.0    # small signals keep the tests fast
FORCE_RATE_HZ = 100.0     # the simulated XELA force rate (robots/sim/sensors.py)


def tone_recordings(categories=("wood", "metals", "polymers"), materials_per_cat: int = 1, takes: int = 6,
                    seconds: float = 0.6, seed: int = 0, friction: bool = True) -> list[Recording]:
    """Category c: a tone at 600 + 1100 c Hz (+ 50 Hz per material) in noise [Pa]; with `friction`,
    also friction 0.3 + 0.2 c N with a 5 + 10 c Hz ripple."""
    rng = np.random.default_rng(seed)
    ns, nf = int(SOUND_RATE_HZ * seconds), int(FORCE_RATE_HZ * seconds)
    ts, tf = np.arange(ns) / SOUND_RATE_HZ, np.arange(nf) / FORCE_RATE_HZ
    out = []
    for ci, cat in enumerate(categories):
        for mi in range(materials_per_cat):
            f0 = 600.0 + 1100.0 * ci + 50.0 * mi
            for k in range(takes):
                s = np.sin(2 * np.pi * f0 * ts + rng.uniform(0, 2 * np.pi)) + 0.3 * rng.standard_normal(ns)
                signals = {"sound": Signal(s, SOUND_RATE_HZ, "Pa")}
                if friction:
                    fr = ((0.3 + 0.2 * ci) * (1 + 0.3 * np.sin(2 * np.pi * (5 + 10 * ci) * tf))
                          + 0.02 * rng.standard_normal(nf))
                    signals["friction"] = Signal(fr, FORCE_RATE_HZ, "N")
                out.append(Recording(signals, surface=f"{cat}{mi}", category=cat, seed=k, source="synthetic"))
    return out
