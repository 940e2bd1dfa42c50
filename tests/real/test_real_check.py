"""`curlbot curl --robot ur5 --check`: the real job's checks from the cell file alone; the arm
is never connected to (so nothing moves)."""

import argparse

import numpy as np
import pytest

from reasoning.errors import ConfigError, CurlbotError

from cell_fakes import fake_cell


class RealClassifier:
    """A stand-in trained on a real cell's recordings (its provenance says so)."""

    modalities = ("sound", "friction", "normal")
    classes = ["wood", "polymers", "metals"]
    info = {"provenance": {"signal_model": "real", "fit": [], "validation": []}}

    def predict_proba(self, recordings):
        return np.array([[0.7, 0.2, 0.1]] * len(recordings))


def _args(cell, **kw):
    base = dict(shot="raise", cell=str(cell), host=None, camera=None, dry_run=False, yes=True, check=True,
                reduced_speed=False, material=None, materials=None, target_distance=0.2, seed=0,
                min_confidence=0.6, classifier=None, analytic=True, friction="class", no_probe=True)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.fixture
def no_connection(monkeypatch):
    import app.commands.real_job as rj

    def refuse(*a, **k):
        raise AssertionError("--check connected to the arm")

    monkeypatch.setattr(rj, "_connect_ur5", refuse)
    monkeypatch.setattr(rj, "connect_and_check", refuse)
    return rj


@pytest.mark.slow
def test_check_passes_on_a_ready_cell_without_connecting(tmp_path, no_connection):
    with fake_cell(tmp_path) as fk:
        lines = no_connection.check_real(_args(fk.path), classifier=RealClassifier())
    assert lines[0].startswith("configuration: shot raise, friction class, probe off")
    assert any(ln.startswith("plan: raise on the class prior within the cell file's limits: release at ")
               for ln in lines)
    assert lines[-1].startswith("not checked without connecting")
    assert fk.arms == []                     # no fake arm was ever made


@pytest.mark.slow
def test_check_refuses_what_the_real_job_would_refuse(tmp_path, no_connection):
    with fake_cell(tmp_path, latency_s=None) as fk:
        with pytest.raises(CurlbotError, match="release latency is not measured.*refused before anything moved"):
            no_connection.check_real(_args(fk.path), classifier=RealClassifier())
        with pytest.raises(ConfigError, match=r"--min-confidence \(min_confidence\) 2.0"):
            no_connection.check_real(_args(fk.path, min_confidence=2.0), classifier=RealClassifier())
        # a friction map fitted in simulation is refused for --friction fused on a real cell
        with pytest.raises(CurlbotError, match="refused before anything moved"):
            no_connection.check_real(_args(fk.path, friction="fused", no_probe=False), classifier=RealClassifier())
    assert fk.arms == []
