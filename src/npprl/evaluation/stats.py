"""Reliable statistics over training runs (Agarwal et al. 2021, ``rliable``; the sweep
extra): interval estimates shared by ``npprl sweep-report`` and ``runs_table --iqm``."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def estimates(
    scores: dict[str, Any], func: Any, reps: int, seed: int = 0
) -> tuple[dict[str, Any], dict[str, NDArray[np.float64]]]:
    """rliable's ``get_interval_estimates`` (point estimates and 95% percentile intervals
    of the stratified bootstrap over runs; a pair of arrays is resampled independently),
    seeded. rliable 1.2's stratified resampling draws from NumPy's global generator
    (``np.random.choice``) whatever ``random_state`` says: here that generator is seeded
    for each estimate, and put back as it was afterwards."""
    from rliable.library import StratifiedBootstrap, StratifiedIndependentBootstrap

    points: dict[str, Any] = {}
    intervals: dict[str, NDArray[np.float64]] = {}
    saved = np.random.get_state()  # noqa: NPY002 (put back below)
    try:
        for key, data in scores.items():
            np.random.seed(seed)  # noqa: NPY002 (rliable draws from the global generator)
            rng = np.random.default_rng(seed)
            if isinstance(data, tuple):
                points[key] = func(*data)
                bootstrap: Any = StratifiedIndependentBootstrap(*data, seed=rng)
            else:
                points[key] = func(data)
                bootstrap = StratifiedBootstrap(data, seed=rng)
            intervals[key] = bootstrap.conf_int(func, reps=reps, size=0.95, method="percentile")
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    return points, intervals


def iqm_by_task(
    scores: NDArray[np.float64], tasks: list[str], reps: int = 2000, seed: int = 0
) -> dict[str, dict[str, Any]]:
    """Per task (a column of ``scores``, runs x tasks) and over all of them ("all"): the
    interquartile mean over runs with its 95% stratified bootstrap interval, the mean, and
    the worst run."""
    from rliable import metrics

    columns = {t: scores[:, [j]] for j, t in enumerate(tasks)} | {"all": scores}
    point, interval = estimates(columns, metrics.aggregate_iqm, reps, seed)
    return {
        t: {
            "runs": int(x.shape[0]),
            "iqm": float(point[t]),
            "iqm_ci": [float(v) for v in np.ravel(interval[t])],
            "mean": float(x.mean()),
            "worst": float(x.mean(axis=1).min()),
        }
        for t, x in columns.items()
    }
