"""Tolerances of the tests that compare two arithmetics, each from a measurement.

docs/reproducibility.md lists every test that compares floats computed in different ways,
what may differ between them (and across machines), and where its tolerance comes from.
A comparison within one arithmetic is exact and needs none of these: the agent's ``predict``
(``npprl.inference``), the plant, the PI, the MPC and the shield give the same bits on any
CPU and at any batch size, so batched against single, a what-if branch against the live
episode, or one machine against another is compared bit for bit.
"""

ACTION_ATOL = 1e-5
"""|a − b| of one actor's float32 actions from two implementations: ``predict``'s fixed-order
sums, PyTorch (MKL and ATen kernels, chosen per CPU and per batch size), onnxruntime (MLAS,
chosen per CPU), SB3's own policy, Captum's float64 copy. Each sums 23 and 128 products of
magnitude <= 1 in its own order, rounding each partial sum to float32, so two of them differ
by a few ulps of the pre-activations: measured (``python -m npprl.bench.arithmetic``, 512
inputs, batches of 1, 7 and 512, nine instruction-set settings, AMD AVX2) <= 3.0e-6 between
PyTorch and ``predict`` and <= 1.4e-6 between onnxruntime and ``predict``; 1.1e-6 over 2,000
random rows between onnxruntime and PyTorch; 1.5e-6 on an Intel AVX-512 machine between
PyTorch batched and single. A wrong weight, a missing squash or a rule left out is off by
far more than 1e-5."""

CRITIC_SCALE_RTOL = 1e-5
"""|Q_a − Q_b| / max |Q| of one critic's float32 values on a batch, from two matrix-product
paths (the fused critic's ``th.baddbmm`` against SB3's ``nn.Linear``). Relative to the
batch's largest value, not to each value: a Q near zero is a sum of terms of the size of
the others, so its rounding is theirs. Measured <= 9e-7 over 20 seeds x batches of 7 and 64
from the observation space, natively and under MKL_CBWR=COMPATIBLE and
ATEN_CPU_CAPABILITY=default (AMD AVX2); an absolute 1e-5 failed at |Q| ~ 58."""
