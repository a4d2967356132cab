"""The environment's ``rgb_array`` view: the operating record of the episode so far.

Three strips, one per objective (PZR pressure, PZR level, RCS temperature), each with its
value at every decision (a dark line), its target (blue) and the target's tolerance band
(light blue), on a shared time axis that grows with the episode; a violation turns the
frame's border red. NumPy only (no plotting library), so that a recorder such as
Gymnasium's ``RecordVideo`` costs microseconds per frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from npprl.envs import mdp
from npprl.envs.core import HeatupCore

WIDTH, HEIGHT = 480, 360
"""Frame size [pixels]."""
_MARGIN = 6
_BACKGROUND = np.array([250, 250, 250], np.uint8)
_VALUE = np.array([30, 30, 30], np.uint8)
_TARGET = np.array([20, 90, 200], np.uint8)
_BAND = np.array([205, 222, 245], np.uint8)
_VIOLATION = np.array([200, 30, 30], np.uint8)
_GRID = np.array([225, 225, 225], np.uint8)


def rows(core: HeatupCore) -> NDArray[np.float64]:
    """(n, 7): each plant's P, V, T, its targets and its violation code now, one row of the
    record ``record_frame`` draws."""
    now = core.now()
    out: NDArray[np.float64] = np.column_stack([now.values, core.targets, now.code])
    return out


def record_frame(seen: Sequence[NDArray[np.float64]]) -> NDArray[np.uint8]:
    """The frame of one plant's rows (``rows``), one per decision so far."""
    a = np.array(seen).reshape(-1, 7)
    return frame(a[:, :3], a[:, 3:6], bool(a[-1:, 6].any()))


def frame(
    values: Sequence[NDArray[np.float64]] | NDArray[np.float64],
    targets: Sequence[NDArray[np.float64]] | NDArray[np.float64],
    violated: bool = False,
    width: int = WIDTH,
    height: int = HEIGHT,
) -> NDArray[np.uint8]:
    """(height, width, 3) uint8: ``values`` and ``targets`` (k, 3) of P, V, T at k decisions."""
    v = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    image = np.empty((height, width, 3), np.uint8)
    image[:] = _BACKGROUND
    strip = (height - 4 * _MARGIN) // 3
    x0, x1 = _MARGIN, width - _MARGIN
    k = len(v)
    xs = x0 + (np.arange(k) * (x1 - x0 - 1) // max(k - 1, 1)) if k else np.zeros(0, int)
    for j in range(3):
        top = _MARGIN + j * (strip + _MARGIN)
        image[top, x0:x1] = _GRID
        image[top + strip - 1, x0:x1] = _GRID
        if k == 0:
            continue
        band = mdp.TOLERANCE[j]
        lo = float(min(v[:, j].min(), (t[:, j] - band).min()))
        hi = float(max(v[:, j].max(), (t[:, j] + band).max()))
        span = max(hi - lo, 1e-9)

        def row(
            x: NDArray[np.float64], top: int = top, lo: float = lo, span: float = span
        ) -> NDArray[np.intp]:
            r = top + (strip - 1) - np.round((x - lo) / span * (strip - 1)).astype(np.intp)
            return np.clip(r, top, top + strip - 1)

        # every pixel column shows the decision at or before it
        columns = np.arange(x0, x1)
        at = np.searchsorted(xs, columns, side="right") - 1
        upper, lower = row(t[at, j] + band), row(t[at, j] - band)
        for c, (u, lo_row) in enumerate(zip(upper.tolist(), lower.tolist(), strict=True)):
            image[u : lo_row + 1, x0 + c] = _BAND
        image[row(t[at, j]), columns] = _TARGET
        _polyline(image, xs, row(v[:, j]), _VALUE)
    if violated:
        image[:3], image[-3:], image[:, :3], image[:, -3:] = (_VIOLATION,) * 4
    return image


def _polyline(
    image: NDArray[np.uint8], xs: NDArray[np.intp], ys: NDArray[np.intp], colour: NDArray[np.uint8]
) -> None:
    """Join consecutive points with vertical runs (the x step is at most a few pixels)."""
    image[ys, xs] = colour
    for i in range(1, len(xs)):
        a, b = sorted((int(ys[i - 1]), int(ys[i])))
        image[a : b + 1, xs[i]] = colour
