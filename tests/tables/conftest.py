"""The tables tests' tiny set: two-modality recordings (tests/synthetic.py), categories differ in tone and friction ripple."""

import pytest

from synthetic import tone_recordings as synth


@pytest.fixture(scope="session")
def tiny_recordings():
    return synth()
