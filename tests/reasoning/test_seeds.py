"""The seed-family registry (reasoning/seeds.py): no two families draw the same material, every
constant that draws materials lies in its family, and the shipped artefacts' recorded draws lie
in the training / calibration families they belong to."""

import ast
import json
from pathlib import Path

import pytest

from reasoning import seeds
from reasoning.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_no_two_families_of_a_namespace_share_a_seed():
    assert seeds.overlapping() == []
    names = [f.name for f in seeds.FAMILIES]
    assert len(set(names)) == len(names)
    # the check itself sees an overlap when there is one
    a = seeds.SeedFamily("a", "training", 0, 10)
    b = seeds.SeedFamily("b", "evaluation", 9, 20)
    c = seeds.SeedFamily("c", "evaluation", 9, 20, namespace=seeds.SHOT_NOISE)
    assert seeds.overlapping((a, b, c)) == [(a, b)]


def test_the_materials_each_family_draws_are_its_own():
    """Drawn at both ends of every draw_unseen family, for every category: no material (by name,
    nor by its drawn properties) comes out of two families, and each name carries a seed of its
    own family."""
    from robots.sim.surfaces import CATEGORIES, draw_unseen

    owner: dict = {}
    props: dict = {}
    for f in seeds.FAMILIES:
        if f.namespace != seeds.DRAW_UNSEEN:
            continue
        for s in sorted({f.lo, f.lo + 1, f.hi - 1} & set(range(f.lo, f.hi))):
            assert seeds.family_of(s) is f
            for c in CATEGORIES:
                for m in draw_unseen(c, 2, s):
                    assert int(m.name.split("_")[-2]) in f
                    key = (m.category, m.mu_kinetic, m.restitution, m.stiffness_n_per_m)
                    assert owner.setdefault(m.name, f.name) == f.name, m.name
                    assert props.setdefault(key, f.name) == f.name, key
    assert seeds.family_of(seeds.MAIN_JOB.hi) is None      # a gap between families: unregistered


def test_out_of_catalog_draws_use_their_own_rng_and_names():
    """draw_out_of_catalog keys its rng [seed, 12], draw_unseen [seed, category index < 8]: equal
    seeds of the two namespaces never seed the same rng, and the names differ in kind."""
    from robots.sim import surfaces

    src = Path(surfaces.__file__).read_text()
    assert "default_rng([int(seed), 0x00C])" in src and "default_rng([int(seed), CATEGORIES.index(category)])" in src
    assert 0x00C not in range(len(surfaces.CATEGORIES))
    f = seeds.family("bench physics out of catalog")
    assert all(m.name.startswith("ooc_") for m in surfaces.draw_out_of_catalog(4, f.lo))


def test_every_constant_that_draws_materials_is_in_its_family():
    from app.benches import curling, physics, pipeline, shipped_model
    from app.simdata.friction_map import CALIBRATION_DRAW_SEED
    from policies.force_sensing import TRAIN_DRAW_SEED
    from robots.sim.cell import MAIN_JOB_DRAW_SEED

    fam = seeds.family
    assert shipped_model.EVAL_UNSEEN_SEED == 1000 and 1000 in fam("shipped-model evaluation, bulk")
    assert shipped_model.EVAL_ARM_SEED == 9001 and 9001 in fam("shipped-model evaluation, arm")
    assert (physics.EVAL_SEED, physics.OOC_SEED) == (610_000, 620_000)
    assert physics.EVAL_SEED in fam("bench physics evaluation") and physics.OOC_SEED in fam("bench physics out of catalog")
    assert CALIBRATION_DRAW_SEED == 700_001 and CALIBRATION_DRAW_SEED in fam("friction-map calibration")
    assert TRAIN_DRAW_SEED == 900_001 and TRAIN_DRAW_SEED in fam("force-network training")
    assert MAIN_JOB_DRAW_SEED == seeds.MAIN_JOB.lo == 500_000
    assert pipeline.SHIPPED_TRAIN_DRAW_SEED in fam("generated training")
    assert curling.DRAWN_SEED == 30_000 and curling.DRAWN_SEED in fam("bench curling, drawn")
    # bench pipeline's never-seen trials (the default base, up to 10000 per shot) stay in its families
    for shot, name in (("slide", "bench pipeline, slide"), ("raise", "bench pipeline, raise"),
                       ("takeout", "bench pipeline, takeout")):
        for i in (0, 39, fam(name).size - 1):
            assert pipeline.trial_seed(pipeline.DEFAULT_SEED, shot, "never_seen", i) in fam(name)


def test_the_shipped_artefacts_drew_in_their_own_families():
    """What the shipped JSON files record: the friction map's calibration and its probe's
    materials were drawn in the calibration family; the force network's in its training family."""
    fmap = json.loads((ROOT / "perception/weights/friction_map.json").read_text())
    prov, probe = fmap["provenance"], fmap["probe"]
    cal = seeds.family("friction-map calibration")
    assert prov["calibration_draw_seed"] in cal
    for name in prov["calibration_materials"] + probe["materials_list"]:
        if name.startswith("unseen_"):
            assert int(name.split("_")[-2]) in cal, name
    force = json.loads((ROOT / "perception/weights/kerzel_sim_force.json").read_text())
    assert force["draw_seed"] in seeds.family("force-network training")


def test_the_main_job_draws_only_in_its_family():
    from robots.sim.cell import draw_surface

    for s in (0, seeds.MAIN_JOB.size - 1):
        name = draw_surface(None, s).name
        assert seeds.family_of(int(name.split("_")[-2])) is seeds.MAIN_JOB
    # before the bound --seed 200001 drew unseen_ceramics_700001_0, a friction-map calibration material
    with pytest.raises(ConfigError, match=r"--seed 200001: expected an integer in \[0, 100000\)"):
        draw_surface(None, 200_001)
    with pytest.raises(ConfigError, match="--seed -1"):
        draw_surface(None, -1)


def test_the_registry_is_pure_and_numpy_free():
    tree = ast.parse(Path(seeds.__file__).read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported <= {"__future__", "dataclasses", "reasoning.errors"}


def test_a_family_refuses_an_offset_outside_it_naming_the_input():
    f = seeds.family("generated training")
    assert f.at(0) == 0 and f.at(999) == 999
    with pytest.raises(ConfigError, match=r"--seed 1000: expected an integer in \[0, 1000\).*generated training"):
        f.at(1000, "--seed")
    with pytest.raises(ConfigError):
        f.at(True)
    with pytest.raises(ConfigError, match="purpose"):
        seeds.SeedFamily("x", "fun", 0, 1)


def test_docs_list_every_family_with_its_range():
    text = (ROOT / "docs/seeds.md").read_text()
    for f in seeds.FAMILIES:
        assert f"| {f.name} |" in text and f"[{f.lo}, {f.hi})" in text, f.name
