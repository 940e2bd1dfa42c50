"""The one registry of seed families: which seeds draw which simulated materials, and what for
(issue 23, item 5).

A simulated material is drawn by `robots.sim.surfaces.draw_unseen(category, n, seed)`: its rng is
`default_rng([seed, category index])` and its name `unseen_<category>_<seed>_<i>`, so two calls
draw the same material exactly when they share (category, seed) and index i. A family is
therefore a bounded half-open range [lo, hi) of *draw seeds* in one namespace, and two families
share no material exactly when their ranges in that namespace are disjoint (tests/reasoning/
test_seeds.py checks the ranges and the drawn materials). `draw_out_of_catalog` keys its rng
`[seed, 12]` and names `ooc_<kind>_<seed>_<i>`, its own namespace; shot-noise seeds draw no
material and have theirs.

Every constant that draws materials is read from here (`family(name).lo`, `.at(offset)`), so a
new bench that takes a range the registry does not list, or one that overlaps, fails the test.
The main job's draws are bounded: `curlbot curl --seed N` draws `MAIN_JOB.at(N)`, N in
[0, MAIN_JOB.size), which keeps it out of every calibration and training family (before the
bound, `--seed 200001` drew `unseen_ceramics_700001_0`, a friction-map calibration material).

Pure data and functions (no numpy): importable from every room.
"""

from __future__ import annotations

from dataclasses import dataclass

from reasoning.errors import ConfigError, UnknownNameError

__all__ = ["DRAW_UNSEEN", "OUT_OF_CATALOG", "SHOT_NOISE", "NAMESPACES", "PURPOSES", "SeedFamily", "FAMILIES",
           "MAIN_JOB", "family", "family_of", "overlapping", "trained_families"]

#: Namespaces: seeds of different namespaces seed different rngs and never draw the same material.
DRAW_UNSEEN = "draw_unseen"              #: robots.sim.surfaces.draw_unseen(category, n, seed)
OUT_OF_CATALOG = "draw_out_of_catalog"   #: robots.sim.surfaces.draw_out_of_catalog(n, seed)
SHOT_NOISE = "shot noise"                #: execute_shot(..., seed): noise only, no material
NAMESPACES = (DRAW_UNSEEN, OUT_OF_CATALOG, SHOT_NOISE)
#: What a family's materials are for; "training" and "calibration" fit a shipped artefact.
PURPOSES = ("training", "calibration", "evaluation", "main job", "bench")


@dataclass(frozen=True)
class SeedFamily:
    """Seeds [lo, hi) of `namespace` reserved for one use. `users`: who draws them (for the reader)."""

    name: str
    purpose: str
    lo: int
    hi: int
    namespace: str = DRAW_UNSEEN
    users: str = ""

    def __post_init__(self) -> None:
        if self.purpose not in PURPOSES:
            raise ConfigError(f"seed family {self.name!r}: purpose {self.purpose!r}; expected one of {PURPOSES}")
        if self.namespace not in NAMESPACES:
            raise ConfigError(f"seed family {self.name!r}: namespace {self.namespace!r}; expected one of {NAMESPACES}")
        if not 0 <= self.lo < self.hi:
            raise ConfigError(f"seed family {self.name!r}: range [{self.lo}, {self.hi}); expected 0 <= lo < hi")

    @property
    def size(self) -> int:
        return self.hi - self.lo

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and not isinstance(seed, bool) and self.lo <= seed < self.hi

    def at(self, offset: int, what: str = "offset") -> int:
        """The family's seed `lo + offset`; `ConfigError` naming `what` unless 0 <= offset < size."""
        if isinstance(offset, bool) or not isinstance(offset, int) or not 0 <= offset < self.size:
            raise ConfigError(f"{what} {offset!r}: expected an integer in [0, {self.size}): it selects draw seed "
                              f"{self.lo} + {what} of the {self.describe()}; other seeds are reserved "
                              "(reasoning/seeds.py)")
        return self.lo + offset

    def describe(self) -> str:
        return f"family '{self.name}' ({self.purpose}: {self.namespace} seeds [{self.lo}, {self.hi}))"


#: Every family, in seed order per namespace. Ranges are the ones in use (the constants that
#: read them keep their values): widening one needs the no-overlap test to pass.
FAMILIES: tuple[SeedFamily, ...] = (
    SeedFamily("generated training", "training", 0, 1_000, users="curlbot generate --seed (the shipped MTCNN: "
               "seed 0, docs/shipped_model.md)"),
    SeedFamily("shipped-model evaluation, bulk", "evaluation", 1_000, 9_001,
               users="bench shipped-model (EVAL_UNSEEN_SEED), bench sensors (its --seed + 1000)"),
    SeedFamily("shipped-model evaluation, arm", "evaluation", 9_001, 10_000, users="bench shipped-model (EVAL_ARM_SEED)"),
    SeedFamily("bench pipeline, slide", "evaluation", 20_000, 30_000,
               users="bench pipeline never-seen trials of the slide (base --seed + index)"),
    SeedFamily("bench curling, drawn", "bench", 30_000, 40_000, users="bench curling --drawn-seed"),
    SeedFamily("bench pipeline, raise", "evaluation", 120_000, 130_000,
               users="bench pipeline never-seen trials of the raise (base + 100000 + index)"),
    SeedFamily("bench pipeline, takeout", "evaluation", 220_000, 230_000,
               users="bench pipeline never-seen trials of the takeout (base + 200000 + index)"),
    SeedFamily("main job", "main job", 500_000, 600_000,
               users="curlbot curl / slide without --surface: draw_surface(None, --seed) draws 500000 + --seed"),
    SeedFamily("bench physics evaluation", "evaluation", 610_000, 620_000, users="bench physics --seed (EVAL_SEED)"),
    SeedFamily("friction-map calibration", "calibration", 700_000, 800_000,
               users="curlbot train-friction --seed (CALIBRATION_DRAW_SEED 700001: the shipped friction map "
                     "and the probe's calibration)"),
    SeedFamily("force-network training", "training", 900_000, 1_000_000,
               users="curlbot train-force (TRAIN_DRAW_SEED 900001: the shipped Kerzel network)"),
    SeedFamily("recognition evaluation", "evaluation", 3_000_000, 3_200_000,
               users="bench recognition: never-seen sets, bulk from 3000000 (EVAL_BULK_SEED), arm from 3100000 (EVAL_ARM_SEED)"),
    SeedFamily("recalibration", "calibration", 3_200_000, 3_300_000, users="bench recognition: temperature-scaling draws, bulk 3200000 (RECAL_BULK_SEED), arm 3250000 (RECAL_ARM_SEED)"),
    SeedFamily("bench physics out of catalog", "evaluation", 620_000, 630_000, namespace=OUT_OF_CATALOG,
               users="bench physics --ooc-seed (OOC_SEED)"),
    SeedFamily("bench curling drawn-shot noise", "bench", 500_000, 1_000_000, namespace=SHOT_NOISE,
               users="bench curling: the drawn surfaces' shots, --seed * 1000003 + 500000 + 100 si + 10 ki + r"),
)

MAIN_JOB = next(f for f in FAMILIES if f.name == "main job")


def family(name: str) -> SeedFamily:
    """The family called `name`; `UnknownNameError` listing the names otherwise."""
    for f in FAMILIES:
        if f.name == name:
            return f
    raise UnknownNameError("seed family", name, [f.name for f in FAMILIES])


def family_of(seed: int, namespace: str = DRAW_UNSEEN) -> SeedFamily | None:
    """The family of `namespace` holding `seed`, or None (an unregistered seed)."""
    return next((f for f in FAMILIES if f.namespace == namespace and seed in f), None)


def overlapping(families: tuple[SeedFamily, ...] = FAMILIES) -> list[tuple[SeedFamily, SeedFamily]]:
    """Every pair of families of one namespace whose ranges share a seed (the registry keeps none)."""
    out = []
    for i, a in enumerate(families):
        for b in families[i + 1:]:
            if a.namespace == b.namespace and a.lo < b.hi and b.lo < a.hi:
                out.append((a, b))
    return out


def trained_families() -> tuple[SeedFamily, ...]:
    """The families whose materials fit a shipped artefact (training or calibration)."""
    return tuple(f for f in FAMILIES if f.purpose in ("training", "calibration"))
