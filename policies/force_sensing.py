"""The shot pipeline's perception for a robot that has only a 3-axis force sensor at the flange:
Kerzel's pressure and lateral-motion HEPs on the arm, classified by Kerzel's two-path network
(seed 000, Sec. III-V), in place of the XELA-Sound swipe and MTCNN (seed 001).

- `explore_cell(cell, probe, seed, k)`: one full exploration on the cell's patch, the pressure
  HEP (compliance) then the lateral-motion HEP with force feedback (300 force-norm samples),
  both from `policies.explore` through `cell.robot` and the mounted `robots.cell.ForceProbe`
  (`cell.mount_force_probe()`); returned as ONE recording carrying both inputs, like the bulk
  explorations the network trains on, and *blind* (`blind`): surface "lane", no category,
  material or Table I ratings, so the classifier sees measurements only.
- Mounting: in the simulator the flange-mounted OptoForce is the tool body held rigidly by the
  jaws, picked from the simulator's truth (`robots.sim.force_probe.SimForceProbe.mount`): a
  sensor bolted to the flange is not located by camera, so the pipeline's locate/grasp stage
  does not exist on this branch. A real force-only UR5 has it mounted before the run.
- The classifier: a Kerzel network whose labels are the eight surface categories the physics
  knows (`reasoning/materials.toml`), trained on bulk explorations of the catalog, Kerzel's 32
  and materials drawn from each category's prior. The project ships it slim
  (`DEFAULT_FORCE_CHECKPOINT`, ~0.5 MB) with its recipe (`RECIPE`); building and evaluating it
  needs the simulator and lives in `app/force_data.py` (`build_force_classifier`,
  `evaluate_force_classifier`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Sequence

import numpy as np

from perception.recording import Recording
from reasoning import seeds as _seeds
from reasoning.errors import ConfigError, CurlbotError
from robots.cell import ForceProbe, Patch

__all__ = [
    "SENSORS",
    "SENSOR_HELP",
    "DEFAULT_FORCE_CHECKPOINT",
    "DEFAULT_FORCE_METADATA",
    "RECIPE",
    "TRAIN_DRAW_SEED",
    "ClassifierMismatchError",
    "checkpoint_kind",
    "check_classifier_for",
    "load_force_classifier",
    "exploration_poses",
    "explore_cell",
    "blind",
    "check_exploration",
    "trained_materials",
]

#: The pipeline's sensor options and what each means.
SENSORS = ("xela", "force")
SENSOR_HELP = {
    "xela": "the handheld XELA-Sound tool (tactile pad + microphone): camera locate, grasp, swipes, MTCNN",
    "force": "a robot with only a 3-axis force sensor at the flange: Kerzel's pressure + lateral HEPs and network",
}

_WEIGHTS = Path(__file__).resolve().parents[1] / "perception" / "weights"
DEFAULT_FORCE_CHECKPOINT = _WEIGHTS / "kerzel_sim_force.pt"
DEFAULT_FORCE_METADATA = _WEIGHTS / "kerzel_sim_force.json"
RECIPE = "curlbot train-force --seed 0 --out perception/weights/kerzel_sim_force.pt (docs/kerzel.md)"

#: Seed of the drawn (prior) materials the shipped network trains on (`app.force_data`). The
#: benches draw their never-seen materials with `draw_unseen(category, n, seed)` for trial seeds
#: from 0 to ~1e5, which never equals this, and the checkpoint lists every material it saw (checked).
TRAIN_DRAW_SEED = _seeds.family("force-network training").at(1)     # 900001 (reasoning/seeds.py)


class ClassifierMismatchError(ConfigError):
    """The classifier checkpoint does not read the recordings the chosen sensor produces."""


# ============================================================================ the classifier
def checkpoint_kind(path: str | Path) -> tuple[str, dict]:
    """("kerzel" | the checkpoint's model name, e.g. "mtcnn", and its header) without building it."""
    from perception.training import read_checkpoint

    ckpt = read_checkpoint(path)
    kind = "kerzel" if "kerzel" in (ckpt.get("info") or {}) else str(ckpt.get("model"))
    return kind, {"model": ckpt.get("model"), "modalities": list(ckpt.get("modalities", [])),
                  "classes": list(ckpt.get("classes", []))}


def check_classifier_for(sensor: str, kind: str, where: str, modalities: Sequence[str]) -> None:
    """Refuse a checkpoint of the other sensor with a message that names both."""
    if sensor not in SENSORS:
        raise ConfigError(f"sensor {sensor!r}; expected one of {list(SENSORS)}")
    if sensor == "force" and kind != "kerzel":
        raise ClassifierMismatchError(
            f"classifier {where} is a {kind!r} network of {list(modalities)} (XELA-Sound recordings), but "
            f"--sensor force records only Kerzel's force_norm + compliance; give a Kerzel checkpoint "
            f"(default {DEFAULT_FORCE_CHECKPOINT.name}) or use --sensor xela")
    if sensor == "xela" and kind == "kerzel":
        raise ClassifierMismatchError(
            f"classifier {where} is a Kerzel network of {list(modalities)} (a 3-axis force sensor), but "
            "--sensor xela records sound + friction + normal with the XELA-Sound tool; give an MTCNN "
            "checkpoint (default the shipped perception/weights/mtcnn_sim_sfn.pt) or use --sensor force")


def load_force_classifier(path: str | Path | None = None, classes: Sequence[str] | None = None,
                          threads: int | None = 1):
    """The Kerzel network for `sensor="force"` (`perception.kerzel_experiments.KerzelClassifier`).

    path: a checkpoint (default the shipped `DEFAULT_FORCE_CHECKPOINT`); an MTCNN checkpoint is a
    `ClassifierMismatchError` naming both. classes: what the physics knows (the material table's
    names); a network with other labels (e.g. Kerzel's 32 materials) is refused.
    """
    import torch

    from perception.kerzel_experiments import KerzelClassifier, load_material_classifier

    p = Path(path) if path is not None else DEFAULT_FORCE_CHECKPOINT
    if not p.exists():
        raise ConfigError(f"{p}: no Kerzel classifier checkpoint; rebuild the shipped one with: {RECIPE}")
    kind, head = checkpoint_kind(p)
    check_classifier_for("force", kind, str(p), head["modalities"])
    clf = load_material_classifier(p)
    assert isinstance(clf, KerzelClassifier)
    if classes is not None:
        unknown = sorted(set(clf.classes) - set(classes))
        if unknown:
            raise ClassifierMismatchError(
                f"classifier {p} predicts {unknown}, which the physics table does not know (it knows "
                f"{sorted(classes)}); train it on surface categories ({RECIPE})")
    if threads is not None:
        torch.set_num_threads(int(threads))
    return clf


# ============================================================================ the arm
def exploration_poses(patch: Patch, robot, k: int, config) -> tuple[np.ndarray, np.ndarray]:
    """(T_above for the pressure HEP, T_start of the lateral line) of exploration `k` on the
    surveyed `patch` (`robots.cell.Patch`): a track along +x centred on the patch, 6 cm further
    in +y for each retry (k = 0, 1, 2 stay inside the 0.30 m wide patch). Tool z down (the
    orientation of `q_home`)."""
    cfg = config
    cx, cy = patch.center_xy_m
    half_w = 0.5 * patch.size_xy_m[1] - 0.03
    y = float(np.clip(cy - 0.06 + 0.06 * k, cy - half_w, cy + half_w))
    T = np.eye(4)
    T[:3, :3] = robot.kin.fk(robot.model.q_home)[:3, :3]
    T_above = T.copy()
    T_above[:3, 3] = (cx, y, patch.top_z_m + cfg.gap_m)
    T_start = T.copy()
    T_start[:3, 3] = (cx - cfg.arc_length_m / 2, y, patch.top_z_m + 0.005)
    return T_above, T_start


def explore_cell(cell, probe: ForceProbe, seed: int, k: int = 0, config=None) -> Recording:
    """One exploration of the sample on the cell's patch (`cell.patch()`) by `cell.robot` with the
    mounted `probe` (`cell.mount_force_probe()`): pressure HEP, then lateral HEP with force
    feedback; one recording with "pressure" (+ compliance) and "force_norm" (300 samples), of
    an unknown sample ("lane", no category, measurements only: what `blind` leaves).
    config: the HEP settings (None: the probe's)."""
    from policies.explore import combine, lateral_arm, pressure_arm, probe_config

    cfg = probe_config(config, probe)
    robot = cell.robot
    T_above, T_start = exploration_poses(cell.patch(), robot, k, cfg)
    # Dither the start height by the sample's local height scale (`height_sigma_m`): it moves
    # the moment of contact within a 10 ms sample period. A real sample's asperities do this by
    # themselves; on the simulator's perfectly flat patch every press would land on the same sample.
    rng = np.random.default_rng([int(seed), 13])
    dz = float(np.clip(rng.normal(0.0, cfg.height_sigma_m), -0.8 * cfg.gap_m, 0.8 * cfg.gap_m))
    T_above[2, 3] += dz
    pr = pressure_arm(robot, probe, T_above, seed=int(seed), config=cfg)
    lat = lateral_arm(robot, probe, T_start, seed=int(seed) + 1, config=cfg, feedback=True)
    return blind(combine(pr, lat))


#: What a recording of an unknown sample may carry: measurements and how they were taken.
_MEASURED = ("procedure", "feedback", "pre_slide_force_n", "threshold_n", "compliance_n_per_s", "t_contact_s",
             "t_threshold_s", "step_m", "log_samples", "log_normal_force_n_mean")


def blind(rec: Recording, name: str = "lane") -> Recording:
    """The recording as a robot would have it of an unknown sample: no surface name, category,
    material or Table I ratings (labels the simulator knows), measurements only."""
    extra = {k: rec.extra[k] for k in _MEASURED if k in rec.extra}
    return dataclasses.replace(rec, surface=name, category=None, extra=extra)


def check_exploration(rec: Recording, k: int) -> Recording:
    """Refuse an exploration that lost contact or holds non-finite values (a sensor fault)."""
    if not rec.contact:
        raise CurlbotError(f"exploration {k + 1}: the lateral HEP lost contact with the surface (recording "
                           "flagged contact=False); nothing to classify")
    rec.validate()
    c = rec.extra.get("compliance_n_per_s")
    if c is None or not np.isfinite(c) or c <= 0:
        raise CurlbotError(f"exploration {k + 1}: compliance {c!r} N/s; expected a positive finite value "
                           "from the pressure HEP")
    return rec


# ============================================================================ training
def trained_materials(clf) -> set[str]:
    """The materials a force classifier saw in training (empty when it does not say)."""
    while not hasattr(clf, "info") and hasattr(clf, "clf"):   # KerzelClassifier -> Classifier
        clf = clf.clf
    info = getattr(clf, "info", {}).get("force_pipeline", {})
    return set(info.get("trained_materials", []))

