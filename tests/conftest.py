"""Test-wide set-up: the test folders have no __init__.py, so this puts `tests/` on sys.path for
the helpers shared across them (`synthetic.py`)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
