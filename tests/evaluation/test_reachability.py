from __future__ import annotations

from scripts.reachability import Cell, grid, reachability, summary

from npprl.envs import mdp


def test_grid_covers_the_task_and_drops_what_the_pt_band_refuses() -> None:
    cells, refused = grid()
    assert refused > 0
    assert all(mdp.target_problem(*c.values) is None for c in cells)
    temps = {c.temperature_c for c in cells}
    pressures = {c.pressure_kgcm2 for c in cells}
    assert min(temps) <= 110.0 and max(temps) >= 180.0 and 174.0 in temps  # Table 1
    assert min(pressures) <= 20.0 and max(pressures) >= 45.0


def test_a_reached_and_a_missed_cell_are_told_apart() -> None:
    cells = [Cell(27.5, 40.0, 140.0)]
    with_pi = reachability("pi", cells=cells)
    assert with_pi["fraction_reached"]["every_snapshot"] == 1.0
    held = reachability("hold", cells=cells)  # devices held: never reaches 140 °C
    assert held["fraction_reached"]["episodes"] == 0.0
    text = summary(held)
    assert "Not reached" in text and "T 140" in text
