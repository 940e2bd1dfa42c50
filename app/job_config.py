"""`curlbot curl --print-config` (issue 26 item 3): each effective setting of the job and where it
came from: a flag typed on the command line, the code's default, the real cell file (path and
section), the material table (path), or another setting of the job. Nothing is built that moves:
the simulated job's settings are the `PipelineConfig` of the flags and the `SimCellConfig` the
simulated cell would be built with; the real job's are its `PipelineConfig` and the cell file as
`load_real_cell` reads it (no connection to the arm).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from dataclasses import dataclass

__all__ = ["Setting", "job_settings"]

#: The real cell file's fields a flag overrides (`app.commands.real_job._load_cfg`).
_CELL_FLAGS = {"host": "host", "reduced_speed": "reduced_speed"}


@dataclass(frozen=True)
class Setting:
    """One effective setting: its name (`pipeline.seed`, `cell.swipe_speed_mps`, `swipe.speed_mps`),
    its value and where the value came from."""

    name: str
    value: object
    source: str

    def as_dict(self) -> dict:
        v = self.value
        return {"name": self.name, "value": v if isinstance(v, (bool, int, float, str, type(None))) else repr(v),
                "source": self.source}


def _flag(parser_dest: str) -> str:
    return "--" + parser_dest.replace("_", "-")


def _pipeline_rows(pcfg, args, given: set[str], extra: dict[str, str]) -> list[Setting]:
    """The job's `PipelineConfig`: a field is the flag's when the flag was typed and the job took its
    value, `extra`'s source when named there, else the default."""
    from app.commands.curl import PIPELINE_FLAGS, pipeline_config

    from_flags = pipeline_config(args)
    rows = []
    for f in dataclasses.fields(pcfg):
        if f.name == "classifier":                  # an in-memory model (benches, tests); the CLI loads a path
            continue
        value, dest = getattr(pcfg, f.name), PIPELINE_FLAGS.get(f.name)
        if f.name in extra:
            source = extra[f.name]
        elif dest in given and value == getattr(from_flags, f.name):
            source = f"flag {_flag(dest)}"
        elif dest in given:
            source = f"default (the job does not use {_flag(dest)})"
        else:
            source = "default"
        rows.append(Setting(f"pipeline.{f.name}", value, source))
    return rows


def _table_source(materials_path, section: str) -> str:
    """Where `reasoning.properties.load_table(materials_path)` reads `section` from."""
    if materials_path is not None:
        return f"material table {materials_path} {section} (flag --materials)"
    from reasoning.properties import DEFAULT_TABLE_PATH

    env = os.environ.get("CURLBOT_MATERIALS")
    return f"material table {env} {section} (environment CURLBOT_MATERIALS)" if env else \
        f"material table {DEFAULT_TABLE_PATH} {section} (default)"


def _sim_rows(args, given: set[str]) -> list[Setting]:
    from app.commands.curl import pipeline_config
    from app.simjob import sim_cell_config

    pcfg = pipeline_config(args)
    rows = _pipeline_rows(pcfg, args, given, {})
    cell = sim_cell_config(pcfg)
    for f in dataclasses.fields(cell):
        if f.name in ("hook", "swipe"):
            continue
        source = (f"pipeline.{f.name}" if not f.name.startswith("block_")
                  else _table_source(pcfg.materials_path, "[classes.<[block] material>] restitution")
                  if f.name == "block_alpha" else _table_source(pcfg.materials_path, "[block]"))
        rows.append(Setting(f"sim_cell.{f.name}", getattr(cell, f.name), source))
    rows += [Setting(f"swipe.{f.name}", getattr(cell.swipe, f.name),
                     "default (robots.cell.SwipeSettings: seed 001 Appendix A)") for f in dataclasses.fields(cell.swipe)]
    return rows


def _real_rows(args, given: set[str]) -> list[Setting]:
    from app.commands.real_job import _load_cfg, _pipeline_config
    from reasoning.config_file import read_toml
    from robots.real.cell_file import CELL_SECTIONS, SWIPE_SETTING_FIELDS

    cfg = _load_cfg(args)
    raw = read_toml(cfg.path, "real-cell file")
    cell_source = {}
    for section, keys in CELL_SECTIONS.items():
        for key, field in keys.items():
            flag = _CELL_FLAGS.get(field)
            cell_source[field] = (f"flag {_flag(flag)}" if flag in given and getattr(args, flag)
                                  else f"cell file {cfg.path} [{section}] {key}" if key in raw.get(section, {})
                                  else f"default (RealCellConfig; no {key} in {cfg.path} [{section}])")
    rows = _pipeline_rows(_pipeline_config(args, cfg), args, given,
                          {"calibration_path": "cell.camera_calibration", "perceive_only": "cell.reduced_speed"})
    rows += [Setting(f"cell.{field}", getattr(cfg, field), source) for field, source in cell_source.items()]
    swipe = cfg.swipe_settings()
    rows += [Setting(f"swipe.{name}", getattr(swipe, name), cell_source[field])
             for name, field in SWIPE_SETTING_FIELDS.items()]
    if "camera" in given:
        rows.append(Setting("cell.devices.fixed_camera.source", cfg.devices.fixed_camera.source, "flag --camera"))
    return rows


def job_settings(args: argparse.Namespace) -> list[Setting]:
    """Every effective setting of `curlbot curl ARGS`' job with its source (module docstring)."""
    from app.cli import given_flags

    given = given_flags(args.argv) if getattr(args, "argv", None) is not None else set()
    return _real_rows(args, given) if args.robot == "ur5" else _sim_rows(args, given)
