"""The main job plans on the perceived friction (issue 15): the belief its decision used is a
function of what the robot observed only (the class probabilities, the swipes' friction ratio
through the friction map, the probe slide as the arm and the lane camera saw it), and
`friction="class"` without a probe is the seed's table."""

from __future__ import annotations

import pytest

from perception.friction import FrictionMap
from app.simjob import run_sim_pipeline
from policies.pipeline import PipelineConfig
from reasoning.decision import mixture_belief
from reasoning.fusion import perceived_friction
from reasoning.properties import default_table


@pytest.fixture(scope="module")
def classifier():
    from perception.shipped import load_default_classifier
    return load_default_classifier()


@pytest.mark.slow
def test_the_fused_belief_is_rebuilt_from_the_observations_alone(classifier):
    rep = run_sim_pipeline(PipelineConfig(shot="raise", seed=3, classifier=classifier))
    ph, pr, pb = rep.physics, rep.perception, rep.probe
    assert ph["friction_source"] == "fused" and ph["from"].endswith("+ probe") and "probe" in rep.timings_s
    pf = perceived_friction("fused", pr["probabilities"], pr["log_friction_ratio"], FrictionMap.load().model,
                            default_table())
    if pf.out_of_catalog:
        assert "OUT OF CATALOG" in " ".join(rep.notes)
    pf = pf.with_probe(pb["release_v_mps"], pb["distance_m"], pb["sigma_m"], pb["bias_m"])
    assert ph["mu_mean"] == pytest.approx(pf.belief.mean, rel=1e-9)
    assert pb["release_from"] == "measured TCP"          # the arm's own reading, not the block body's
    lo, hi = ph["interval_90"]
    assert lo < ph["mu_median"] < hi


@pytest.mark.slow
def test_class_source_without_probe_is_the_seed_table(classifier):
    rep = run_sim_pipeline(PipelineConfig(shot="raise", seed=3, classifier=classifier, friction="class", probe=False))
    assert rep.physics["from"] == "class table" and "probe" not in rep.timings_s and not rep.probe
    assert rep.physics["mu_mean"] == pytest.approx(mixture_belief(rep.perception["probabilities"]).mean)
