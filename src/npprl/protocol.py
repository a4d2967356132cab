"""The fixed numbers of npprl's experimental protocol, in one place: the episode length and
the seed range of every kind of episode.

Episode k of a kind uses seed ``FIRST + k``; the ranges never meet (each kind uses far fewer
episodes than the gap to the next). Training episodes are drawn by the run's own generator
(``npprl train --seed``), not from these ranges.
"""

from __future__ import annotations

DECISION_S = 60
"""Plant seconds between two decisions (one environment step)."""
EPISODE_STEPS = 360
"""Decisions per episode: 21,600 s (6 h) of plant time."""

VALIDATION_SEED = 900_000
"""Validation during training (the best model is chosen on these)."""
TUNING_SEED = 5_000_000
"""Tuning of the classical controllers (PI gains, MPC settings); suite j of the tuning uses
``TUNING_SEED + 100_000 * j + k``."""
TEST_SEED = 10_000_000
"""The test episodes a training run ends with (its report)."""
EVALUATION_SEED = 20_000_000
"""The suites' evaluation episodes: docs/results.md, docs/safety.md, ``npprl evaluate``."""
REACHABILITY_SEED = 30_000_000
"""The reachability map's episodes."""
