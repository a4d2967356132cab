"""The external check against Kim (1984)'s measured insurge: what agrees, and the known gap."""

from __future__ import annotations

import numpy as np
from scripts.plant_validation import table

from npprl.plant.validation import LEVEL_END_PCT, PRESSURE, partially_full_insurge


def test_insurge_mass_bookkeeping_matches_the_measured_level() -> None:
    c = partially_full_insurge()
    assert abs(c.model_level_end_pct - LEVEL_END_PCT) < 3.0
    # before the insurge starts (t < 22 s) nothing moves: the rig starts consistent
    assert np.allclose(c.model_pa[:2], PRESSURE[:2, 1], rtol=2e-3)


def test_the_model_is_stiffer_than_the_rig_by_the_documented_factor() -> None:
    """docs/plant-model.md reports a ~7x pressure rise (no wall node, weak insurge
    condensation); a change of the physics that moves it should update the docs."""
    c = partially_full_insurge()
    assert 5.0 < c.peak_rise_ratio < 9.0
    assert np.all(c.model_pa[2:] > c.measured_pa[2:])  # conservative: always above
    assert "model / measured" in table(c)
