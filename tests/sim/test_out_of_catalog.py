"""draw_out_of_catalog: materials no category's prior holds, reproducibly, catalog untouched."""

from __future__ import annotations

import pytest

from reasoning.errors import UnknownNameError
from robots.sim.surfaces import (CATEGORY_PRIORS, OUT_OF_CATALOG, OUT_OF_CATALOG_KINDS, catalog,
                                 draw_out_of_catalog, draw_unseen)


def _inside(r, x: float) -> bool:
    return r.lo <= x <= r.hi


def test_no_category_prior_holds_an_out_of_catalog_material():
    for s in draw_out_of_catalog(40, seed=11):
        assert s.category == OUT_OF_CATALOG
        for cat, p in CATEGORY_PRIORS.items():
            held = (_inside(p.mu_kinetic, s.mu_kinetic) and _inside(p.stiffness_n_per_m, s.stiffness_n_per_m)
                    and _inside(p.roughness_rms_m, s.roughness_rms_m) and _inside(p.f1_hz, s.modal_freqs_hz[0]))
            assert not held, f"{s.name} fits {cat}'s prior"


def test_the_friction_kinds_lie_outside_every_category_friction_range():
    lo = min(p.mu_kinetic.lo for p in CATEGORY_PRIORS.values())
    hi = max(p.mu_kinetic.hi for p in CATEGORY_PRIORS.values())
    for s in draw_out_of_catalog(30, seed=12, kinds=("slippery", "grippy", "abrasive")):
        assert s.mu_kinetic < lo or s.mu_kinetic > hi


def test_round_robin_over_kinds_reproducible_and_seeded():
    a, b, c = draw_out_of_catalog(8, seed=3), draw_out_of_catalog(8, seed=3), draw_out_of_catalog(8, seed=4)
    assert a == b and a != c
    kinds = list(OUT_OF_CATALOG_KINDS)
    assert [s.name.split(f"_{3}_")[0][4:] for s in a] == kinds + kinds


def test_it_moves_no_catalog_or_category_draw():
    assert catalog()["pvc_board"].mu_kinetic == 0.35
    before = draw_unseen("stones", 3, seed=5)
    draw_out_of_catalog(5, seed=5)
    assert draw_unseen("stones", 3, seed=5) == before


def test_unknown_kind_is_refused_by_name():
    with pytest.raises(UnknownNameError, match="slippery"):
        draw_out_of_catalog(2, seed=1, kinds=("lava",))
