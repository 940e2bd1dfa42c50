"""The main job on a real UR5: the cell file.

What a real cell is lives in robots/ (robots/ imports no policies/): `robots.real.cell` reads the
cell file (`load_real_cell`; template `policies/configs/real_ur5.toml`, sections in
docs/real_cell.md) and runs the cell (`RealCell`). The dry run of the job is the job itself on
a checking robot (`app.dry_run`). This module keeps the names the app and the tests have used.
Nothing here has run on hardware.
"""

from __future__ import annotations

from robots.real.cell import DEFAULT_REAL_CELL, RealCellConfig, load_real_cell

__all__ = ["DEFAULT_REAL_CELL", "RealCellConfig", "load_real_cell"]
