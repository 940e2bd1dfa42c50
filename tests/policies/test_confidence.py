"""The "swipe again while unsure" rule (policies.confidence), shared by the job and the friction map."""
from types import SimpleNamespace

import numpy as np
import pytest

from policies.confidence import sense_until_confident


def _sensor(rows):
    taken = []

    def classify(k):
        taken.append(k)
        return np.array(rows[k])
    return classify, taken


@pytest.mark.parametrize("rows, expect", [
    ([[0.9, 0.1], [0.1, 0.9]], 1),            # confident at once: one recording
    ([[0.5, 0.5], [0.9, 0.1]], 2),            # unsure, then the mean (0.7) is confident
    ([[0.5, 0.5], [0.55, 0.45], [0.9, 0.1]], 3),   # mean 0.525 after two: a third
    ([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], 3),   # never confident: capped at 3
])
def test_senses_again_only_while_the_mean_stays_below_the_threshold(rows, expect):
    classify, taken = _sensor(rows)
    told = []
    out = sense_until_confident(classify, 0.6, 3, lambda n, top: told.append((n, round(top, 3))))
    assert taken == list(range(expect)) and len(out) == expect
    np.testing.assert_array_equal(out, np.array(rows[:expect], float))
    assert [n for n, _ in told] == list(range(1, expect))       # told before each further recording
    assert all(top < 0.6 for _, top in told)


def test_the_friction_map_takes_the_swipes_the_rule_takes(monkeypatch):
    """perceive_bulk's used swipes and belief are the rule's: a surface the fake classifier is
    sure of keeps one swipe, an unsure one two (with the mean of both as its probabilities)."""
    import app.simdata.friction_map as fm
    import app.simdata.swipes as swipes
    import perception.friction as friction

    rows = {"sure": [[0.8, 0.2], [0.1, 0.9]], "unsure": [[0.5, 0.5], [0.9, 0.1]]}

    class Clf:
        classes = ("a", "b")

        def predict_proba(self, recs):
            return np.array([rows[r.surface][r.take] for r in recs])

    monkeypatch.setattr(swipes, "generate", lambda surfaces, takes, seed, progress=False: [
        SimpleNamespace(surface=surfaces[0].name, take=t) for t in range(takes)])
    monkeypatch.setattr(friction, "friction_ratio", lambda r: np.exp(0.1 * (r.take + 1)))
    monkeypatch.setattr(friction, "slip_index", lambda r: 0.0)
    surfaces = [SimpleNamespace(name=n, category="wood", mu_kinetic=0.3) for n in rows]
    sure, unsure = fm.perceive_bulk(surfaces, Clf(), seed=1, takes=2, min_confidence=0.6)
    assert sure.swipes == 1 and sure.probabilities == (0.8, 0.2) and sure.log_ratios == pytest.approx((0.1,))
    assert unsure.swipes == 2 and unsure.probabilities == pytest.approx((0.7, 0.3))
    assert unsure.log_ratios == pytest.approx((0.1, 0.2)) and len(sure.all_log_ratios) == 2
