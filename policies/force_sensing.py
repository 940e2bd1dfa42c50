"""The shot pipeline's perception for a robot that has only a 3-axis force sensor at the flange:
Kerzel's pressure and lateral-motion HEPs on the arm, classified by Kerzel's two-path network
(seed 000, Sec. III-V), in place of the XELA-Sound swipe and MTCNN (seed 001).

- `explore_lane_surface`: one full exploration on the arm, the pressure HEP (compliance) then
  the lateral-motion HEP with force feedback (300 force-norm samples), both from
  `policies.explore` through the `robots.interface.Robot` interface; returned as ONE recording
  carrying both inputs, like the bulk `explore_bulk`, and then made *blind* (`blind`): surface
  name, category, material and Table I ratings removed, so the classifier sees measurements only.
- `mount_sensor`: in the simulator the flange-mounted OptoForce is the tool body held rigidly
  by the jaws (its pad is the dome), put there from the simulator's truth (`SimUR5.pick_tool`):
  a sensor bolted to the flange is not located by camera, so the pipeline's locate/grasp stage
  does not exist on this branch. A real force-only UR5 has it mounted before the run.
- The classifier: a Kerzel network whose labels are the eight surface categories the physics
  knows (`reasoning/materials.toml`), trained on bulk explorations (`policies.explore.generate`)
  of the catalog, Kerzel's 32 and materials drawn from each category's prior. The project
  ships it slim (`DEFAULT_FORCE_CHECKPOINT`, ~0.5 MB) with its recipe (`RECIPE`,
  `build_force_classifier`); `evaluate_force_classifier` measures it on seen and never-seen
  materials, bulk and arm.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from perception.recording import Recording
from reasoning.errors import ConfigError, CurlbotError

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
    "mount_sensor",
    "exploration_poses",
    "explore_lane_surface",
    "blind",
    "training_surfaces",
    "build_force_classifier",
    "evaluate_force_classifier",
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

#: Seed of the drawn (prior) materials the shipped network trains on. The benches draw their
#: never-seen materials with `draw_unseen(category, n, seed)` for trial seeds from 0 to ~1e5,
#: which never equals this, and the checkpoint lists every material it saw (checked).
TRAIN_DRAW_SEED = 900001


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
def mount_sensor(robot) -> None:
    """Simulation: the OptoForce-like sensor at the flange = the tool body held by the jaws
    (ground-truth pick, see the module doc). Raises `RobotError` if the jaws miss it."""
    robot.pick_tool()


def exploration_poses(world, robot, k: int, config=None) -> tuple[np.ndarray, np.ndarray]:
    """(T_above for the pressure HEP, T_start of the lateral line) of exploration `k` on the
    patch: a track along +x centred on the patch, 6 cm further in +y for each retry (k = 0, 1,
    2 stay inside the 0.30 m wide patch). Tool z down (the orientation of `q_home`)."""
    from policies.explore import ExploreConfig

    cfg = config or ExploreConfig()
    cx, cy = world.config.patch_center_xy_m
    half_w = 0.5 * world.config.patch_size_m[1] - 0.03
    y = float(np.clip(cy - 0.06 + 0.06 * k, cy - half_w, cy + half_w))
    T = np.eye(4)
    T[:3, :3] = robot.kin.fk(robot.model.q_home)[:3, :3]
    T_above = T.copy()
    T_above[:3, 3] = (cx, y, world.patch_top_z_m + cfg.gap_m)
    T_start = T.copy()
    T_start[:3, 3] = (cx - cfg.arc_length_m / 2, y, world.patch_top_z_m + 0.005)
    return T_above, T_start


def explore_lane_surface(robot, world, surface, seed: int, k: int = 0, config=None) -> Recording:
    """One exploration of the sample under the arm: pressure HEP, then lateral HEP with force
    feedback; one recording with "pressure" (+ compliance) and "force_norm" (300 samples).
    The surface object is what the signal model synthesises from (the simulator's truth); the
    result still carries its labels: pass it through `blind` before a classifier sees it."""
    from policies.explore import ExploreConfig, combine, lateral_arm, pressure_arm

    cfg = config or ExploreConfig()
    T_above, T_start = exploration_poses(world, robot, k, cfg)
    # The simulated patch is perfectly flat; a real sample's local height at the contact point
    # is not (`height_sigma_m`, as the bulk path draws it), which moves the moment of contact
    # within a 10 ms sample period: without it every arm press would land on the same sample.
    rng = np.random.default_rng([int(seed), 13])
    dz = float(np.clip(rng.normal(0.0, cfg.height_sigma_m), -0.8 * cfg.gap_m, 0.8 * cfg.gap_m))
    T_above[2, 3] += dz
    pr = pressure_arm(robot, surface, T_above, seed=int(seed), config=cfg)
    lat = lateral_arm(robot, surface, T_start, seed=int(seed) + 1, config=cfg, feedback=True)
    return combine(pr, lat)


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
def training_surfaces(draw_per_category: int = 24, draw_seed: int = TRAIN_DRAW_SEED):
    """(named, drawn): the catalog's 52 and Kerzel's 32 surfaces, and `draw_per_category`
    materials drawn from each category's prior (so that the network learns the categories, not
    52 particular samples: the lane may hold a material never seen)."""
    from robots.sim import surfaces as S

    named = sorted(S.catalog().values(), key=lambda s: s.name) + list(S.kerzel_catalog().values())
    drawn = [d for c in S.CATEGORIES for d in S.draw_unseen(c, draw_per_category, draw_seed)]
    return named, drawn


def build_force_classifier(out: str | Path | None, seed: int = 0, repeats: int = 6, draw_per_category: int = 24,
                           drawn_repeats: int = 3, config: str = "kerzel_fast", epochs: int | None = None,
                           named: Sequence | None = None, progress: bool = True):
    """Train the force pipeline's Kerzel network (labels = surface category) and save it slim.

    Data: `repeats` bulk explorations of each named surface and `drawn_repeats` of each drawn
    one (`training_surfaces`), seeded from `seed`; a random 80/10/10 split (Sec. V) whose
    validation share drives `config`'s early stopping (kerzel_fast: patience 10, at most 400
    epochs, SGD + Nesterov as Sec. V). Returns (classifier, info); info is also stored in the
    checkpoint (`info["force_pipeline"]`: trained materials, recipe, split accuracies).
    `named` replaces the named surfaces (tests train a tiny network on a few).
    """
    import torch

    from perception.kerzel_experiments import load_kerzel_config, random_split, train_kerzel
    from policies.explore import generate

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    all_named, drawn = training_surfaces(draw_per_category)
    named = all_named if named is None else list(named)
    recs = generate(named, repeats, seed, progress=progress)
    if drawn:
        recs += generate(drawn, drawn_repeats, seed + 1, progress=progress)
    t_gen = time.perf_counter() - t0
    # train_kerzel's "material" task reads r.material: label each exploration with its category
    rel = [dataclasses.replace(r, extra={**r.extra, "material": r.category}) for r in recs]
    cfg, ks = load_kerzel_config(config, seed=seed, epochs=epochs)
    tr, val, te = random_split(len(rel), ks.split, seed)
    kc, feats, how = train_kerzel(rel, "material", "full", cfg, ks, tr, val, progress=progress)
    p = kc.predict_proba([rel[i] for i in te])
    test_acc = float(np.mean([kc.classes[j] == rel[i].category for j, i in zip(p.argmax(1), te)]))
    info = {
        "labels": "surface category", "classes": list(kc.classes), "seed": int(seed), "config": config,
        "recipe": RECIPE if named is all_named else "(custom surfaces)", "explorations": len(recs), "repeats": repeats, "drawn_repeats": drawn_repeats,
        "draw_per_category": draw_per_category, "draw_seed": TRAIN_DRAW_SEED,
        "trained_materials": sorted({r.surface for r in recs}),
        "split_test_accuracy": test_acc, "generate_s": round(t_gen, 1), "train_s": round(how["train_s"], 1),
        "epochs_run": how["epochs_run"], "best_epoch": how["best_epoch"], "optimizer_used": how["optimizer_used"],
        "early_stopping": how["early_stopping"],
    }
    kc.clf.info["kerzel"]["task"] = "category"
    kc.clf.info["force_pipeline"] = info
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        kc.save(out)                      # the model alone: no optimiser or resume state
    return kc, info


def trained_materials(clf) -> set[str]:
    """The materials a force classifier saw in training (empty when it does not say)."""
    while not hasattr(clf, "info") and hasattr(clf, "clf"):   # KerzelClassifier -> Classifier
        clf = clf.clf
    info = getattr(clf, "info", {}).get("force_pipeline", {})
    return set(info.get("trained_materials", []))


def _accuracy(clf, recs: Sequence[Recording]) -> float:
    if not recs:
        return float("nan")
    p = clf.predict_proba([blind(r) for r in recs])
    return float(np.mean([clf.classes[j] == r.category for j, r in zip(p.argmax(1), recs)]))


def evaluate_force_classifier(clf, seed: int = 7, bulk_repeats: int = 2, unseen_per_category: int = 6,
                              arm_seen: int = 8, arm_unseen: int = 8, progress: bool = True) -> dict:
    """Accuracy [-] of a force classifier on fresh explorations (seed `seed`, never the training's):

    bulk/seen: `bulk_repeats` new bulk explorations of every catalog surface (materials it trained on);
    bulk/unseen: of `unseen_per_category` never-seen materials per category (`draw_unseen(.., seed)`);
    arm/seen and arm/unseen: one arm exploration each of `arm_seen` catalog surfaces (one per
    category in turn) and `arm_unseen` never-seen ones, and bulk explorations of the SAME
    surfaces (`bulk_of_arm_*`), so that arm and bulk are compared on equal footing.
    """
    from tqdm import tqdm

    from policies.explore import ExploreConfig, generate, prepare_sim_sample
    from robots.sim import surfaces as S
    from robots.sim.world import World
    from robots.sim_ur5 import SimUR5

    cat = sorted(S.catalog().values(), key=lambda s: s.name)
    unseen = [d for c in S.CATEGORIES for d in S.draw_unseen(c, unseen_per_category, seed)]
    seen_names = trained_materials(clf)
    leaked = sorted(s.name for s in unseen if s.name in seen_names)
    if leaked:
        raise ConfigError(f"'unseen' materials {leaked[:3]}... are in the classifier's training set; "
                          f"choose another seed than {seed}")
    out: dict = {"seed": seed, "chance": 1.0 / len(clf.classes)}
    out["bulk_seen"] = _accuracy(clf, generate(cat, bulk_repeats, seed, progress=False))
    out["bulk_unseen"] = _accuracy(clf, generate(unseen, bulk_repeats, seed, progress=False))
    by_cat = {c: [s for s in cat if s.category == c] for c in S.CATEGORIES}
    arm_s = [by_cat[S.CATEGORIES[i % len(S.CATEGORIES)]][i // len(S.CATEGORIES)] for i in range(arm_seen)]
    arm_u = [unseen[(i % len(S.CATEGORIES)) * unseen_per_category + i // len(S.CATEGORIES)]
             for i in range(min(arm_unseen, len(unseen)))]
    cfg = ExploreConfig()
    world = World(seed=seed)
    try:
        robot = SimUR5(world)
        mount_sensor(robot)
        arm: dict[str, list] = {"seen": [], "unseen": []}
        jobs = [("seen", s) for s in arm_s] + [("unseen", s) for s in arm_u]
        for i, (which, s) in enumerate(tqdm(jobs, desc="arm explorations", unit="exploration",
                                            disable=not progress, leave=False)):
            prepare_sim_sample(world, s, cfg)
            arm[which].append(explore_lane_surface(robot, world, s, seed * 1000 + i, k=i % 3, config=cfg))
    finally:
        world.close()
    for which, surfs in (("seen", arm_s), ("unseen", arm_u)):
        out[f"arm_{which}"] = _accuracy(clf, arm[which])
        out[f"bulk_of_arm_{which}"] = _accuracy(clf, generate(surfs, 4, seed + 1, progress=False))
        out[f"arm_{which}_surfaces"] = [s.name for s in surfs]
    # agreement of the network's inputs, arm vs bulk, on the same surfaces
    bulk = generate(arm_s + arm_u, 4, seed + 1, progress=False)
    recs = arm["seen"] + arm["unseen"]
    fa = np.array([r.signals["force_norm"].data[20:280].mean() for r in recs])
    fb = np.array([np.mean([b.signals["force_norm"].data[20:280].mean() for b in bulk[4 * j:4 * j + 4]])
                   for j in range(len(recs))])
    ca = np.array([r.extra["compliance_n_per_s"] for r in recs])
    cb = np.array([np.mean([b.extra["compliance_n_per_s"] for b in bulk[4 * j:4 * j + 4]]) for j in range(len(recs))])
    out["force_norm_arm_vs_bulk_rel_max"] = float(np.max(np.abs(fa / fb - 1)))
    out["compliance_arm_vs_bulk_rel_max"] = float(np.max(np.abs(ca / cb - 1)))
    return out


def write_metadata(info: dict, path: str | Path = DEFAULT_FORCE_METADATA) -> Path:
    path = Path(path)
    path.write_text(json.dumps(info, indent=2, default=float) + "\n")
    return path
