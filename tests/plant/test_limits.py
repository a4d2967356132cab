from __future__ import annotations

import numpy as np
import pytest

from npprl.plant import Violation, pt_bounds, violation


def test_pt_curve_points_from_the_code() -> None:
    lo, hi = pt_bounds([37.0, 149.0, 179.0, 204.0, 110.0])
    np.testing.assert_allclose(lo, [17.0, 17.0, 20.0, 31.6, 17.0])
    np.testing.assert_allclose(hi[[0, 4]], [29.5, 45.6])


def test_pt_curve_interpolates_linearly() -> None:
    lo, hi = pt_bounds(191.5)
    assert lo == pytest.approx((20.0 + 31.6) / 2)
    lo, hi = pt_bounds(79.25)
    assert hi == pytest.approx((30.5 + 36.5) / 2)


@pytest.mark.parametrize(
    ("p", "v", "t", "expected"),
    [
        (26.0, 50.0, 80.0, Violation.NONE),
        (26.0, 16.9, 80.0, Violation.LEVEL_LOW),
        (26.0, 99.1, 80.0, Violation.LEVEL_HIGH),
        (16.9, 50.0, 80.0, Violation.PT_LOW),
        (31.0, 50.0, 50.0, Violation.PT_HIGH),
        (30.0, 50.0, 180.0, Violation.NONE),
        (20.0, 50.0, 185.0, Violation.PT_LOW),
    ],
)
def test_violation_codes(p: float, v: float, t: float, expected: Violation) -> None:
    assert violation(p, v, t) == expected


def test_violation_is_vectorised_and_labelled() -> None:
    codes = violation([26.0, 16.0], [50.0, 10.0], [80.0, 80.0])
    assert codes.tolist() == [0, 1]
    assert Violation(codes[1]).label == "level_low"
    assert Violation.NONE.label is None
