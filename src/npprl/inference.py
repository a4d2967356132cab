"""A network's acting arithmetic in a fixed order: the same bits on every CPU, at every batch size.

PyTorch's float32 matrix products on the CPU go to MKL (or oneDNN), which picks a kernel per
CPU (SSE, AVX2, AVX-512) and per matrix shape, each summing the products in its own order.
The shipped agent's actions so differ in the last bits between an Intel AVX-512 machine and
an AMD AVX2 one, and on one machine between a batch of 1, 2 and 256 rows
(docs/reproducibility.md). In a closed loop a last bit is not always harmless: the charging
and letdown valves step 3.76 % only when the setpoint is 3.76 % away, so one bit can decide
a step, and the episode after it.

Here a dense layer is, for every row alone, the sum over its inputs in increasing order,
one float32 multiply and one float32 add per term (IEEE-754 round to nearest: Numba compiles
without fastmath, so no fused multiply-add and no reassociation), the bias added last.
``tanh`` and ``exp`` are evaluated in float64 from + − × ÷ alone (no libm, whose variants are
chosen per CPU too) and rounded once to float32. The result depends on the weights and the
row, not on the CPU, the SIMD width, the BLAS, the thread count or the rows beside it; the
tests check it against PyTorch to float32 precision and against itself bit for bit under
other instruction sets (``make test-arithmetic``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts (fdlibm's): n * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_EXP_TERMS = 14  # Taylor terms of exp(r), |r| <= ln2 / 2: the 15th is below 5e-18 of it
_TANH_SERIES_BELOW = 0.015625  # |x| under 2^-6: the series, where 1 - exp(-2|x|) cancels
_TANH_ONE_ABOVE = 19.0  # |x| over it: tanh is within 1e-16 of ±1


@njit(cache=True)
def _exp64(z: float) -> float:
    """exp(z) [-] for |z| < 700, from + − × ÷ alone: z = n ln2 + r, |r| <= ln2 / 2, exp(r)
    by its Taylor series (Horner), times 2^n by doubling or halving (exact)."""
    n = int(np.floor(z * _INV_LN2 + 0.5))
    r = (z - n * _LN2_HI) - n * _LN2_LO
    p = 1.0
    for k in range(_EXP_TERMS, 0, -1):
        p = 1.0 + p * r / k
    for _ in range(n):
        p *= 2.0
    for _ in range(-n):
        p *= 0.5
    return p


@njit(cache=True)
def _tanh64(x: float) -> float:
    """tanh(x) [-] in float64 to ~1e-15 relative, from + − × ÷ alone."""
    y = abs(x)
    if y >= _TANH_ONE_ABOVE:
        t = 1.0
    elif y < _TANH_SERIES_BELOW:
        # x - x^3/3 + 2x^5/15 - 17x^7/315 + 62x^9/2835: the next term is < 1e-20 of x
        y2 = y * y
        t = y * (1.0 + y2 * (-1 / 3 + y2 * (2 / 15 + y2 * (-17 / 315 + y2 * (62 / 2835)))))
    else:
        e = _exp64(-2.0 * y)
        t = (1.0 - e) / (1.0 + e)
    return math.copysign(t, x)  # exact; keeps tanh(-0) = -0


@njit(cache=True)
def _rounded(x: NDArray[np.float32], of_tanh: bool) -> NDArray[np.float32]:
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            v = np.float64(x[i, j])
            out[i, j] = np.float32(_tanh64(v) if of_tanh else _exp64(v))
    return out


def tanh(x: NDArray[np.float32]) -> NDArray[np.float32]:
    """tanh of a 2-D float32 array, each element rounded once from float64."""
    return _rounded(x, True)


def exp(x: NDArray[np.float32]) -> NDArray[np.float32]:
    """exp of a 2-D float32 array of values in (-700, 700) (a standard deviation from its
    log), each element rounded once from float64."""
    return _rounded(x, False)


@njit(cache=True)
def dense(
    x: NDArray[np.float32], weight_t: NDArray[np.float32], bias: NDArray[np.float32], relu: bool
) -> NDArray[np.float32]:
    """``x @ weight_t + bias`` (then ReLU with ``relu``) for x (n, K), weight_t (K, M),
    bias (M,), float32: for each row, products added in increasing k, then the bias."""
    n, width = x.shape
    m = weight_t.shape[1]
    out = np.zeros((n, m), dtype=np.float32)
    for i in range(n):
        row = out[i]
        for k in range(width):
            xk = x[i, k]
            for j in range(m):
                row[j] = row[j] + xk * weight_t[k, j]
        for j in range(m):
            v = row[j] + bias[j]
            row[j] = v if (v > 0.0 or not relu) else np.float32(0.0)
    return out


Layer = tuple[NDArray[np.float32], NDArray[np.float32]]
"""(weight transposed, (in, out); bias, (out,)), float32 and C-contiguous."""


def layer(weight: Any, bias: Any) -> Layer:
    """A layer from an (out, in) weight and an (out,) bias, as ``dense`` takes it."""
    w = np.ascontiguousarray(np.asarray(weight, dtype=np.float32).T)
    b = np.ascontiguousarray(np.asarray(bias, dtype=np.float32))
    if w.ndim != 2 or b.shape != (w.shape[1],):
        raise ValueError(
            f"a layer needs an (out, in) weight and an (out,) bias, not {w.T.shape}, {b.shape}"
        )
    return w, b


def mlp(x: NDArray[np.float32], hidden: list[Layer]) -> NDArray[np.float32]:
    """The hidden layers, each dense then ReLU, over float32 rows ``x``."""
    h = np.ascontiguousarray(x, dtype=np.float32)
    for w, b in hidden:
        h = dense(h, w, b, True)
    return h
