"""Golden traces: fixed seeds of every suite, run by the PI and the shipped agent (and one
episode each of the MPC and of random actions through the shield), their per-second operating
records hashed. A refactoring that changes nothing a user sees leaves every hash as it is.

What the bits depend on (docs/reproducibility.md, measured): the plant,
the PI, the MPC and the shield are Numba float64 and NumPy, the agent acts in
``npprl.inference``'s fixed-order float32 arithmetic; none of them depends on the CPU, its
SIMD width, the BLAS or the batch size (the same records on an Intel AVX-512 and an AMD
AVX2 machine, and under ``python -m npprl.bench.arithmetic run``'s baseline code paths).
They do depend on the versions of the libraries that compute them: ``FINGERPRINT``. So:

- where the fingerprint equals the stored one, on any CPU, every record's SHA-256 and every
  summary (final P, V, T, return, steps, the record's column sums) equal the stored ones,
  bit for bit;
- elsewhere (another NumPy, Numba, CoolProp, PyTorch, Python or architecture), the summaries
  equal the stored ones to ``OTHER_FINGERPRINT_RTOL``, from a measurement: moving every
  action of these episodes by one float32 ulp (another arithmetic's last bit) changes a
  summary by at most SENSITIVITY_MEASURED relative (``python -m npprl.bench.arithmetic``).

Regenerate (only for a change meant to change behaviour, and say so in the commit):

    python tests/test_golden_traces.py --write
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.arithmetic]

DATA = Path(__file__).parent / "data" / "golden-traces.json"
SEED = 20_000_000
EPISODES = 2
CASES: list[tuple[str, str, int, bool]] = [
    *((c, s, EPISODES, False) for c in ("pi", "pretrained") for s in ("paper-heatup",
      "table1", "cooldown-a", "cooldown-b", "target-steps", "robustness", "tech-spec")),
    ("mpc", "table1", 1, False),
    ("random", "paper-heatup", 1, True),
]  # fmt: skip
"""(controller, suite, episodes, shield)."""


SENSITIVITY_MEASURED = 4.5e-8
OTHER_FINGERPRINT_RTOL = 1e-6


def fingerprint() -> dict[str, str]:
    """What the records' bits depend on: the versions of what computes them, and whether the
    CPU has FMA and AVX2 (glibc picks its ``exp``, which the plant calls, by them: the two
    variants differ in the last bit on about 0.06% of arguments), not which CPU it is."""
    from importlib.metadata import version

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as cpu
    except ImportError:  # NumPy 1
        from numpy.core._multiarray_umath import __cpu_features__ as cpu

    return {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "libc": "-".join(platform.libc_ver()),
        "fma_avx2": str(bool(cpu.get("FMA3") and cpu.get("AVX2"))),
        **{name: version(name) for name in ("numpy", "numba", "llvmlite", "CoolProp", "torch")},
    }


def run_case(controller: str, suite: str, n: int, shield: bool) -> dict[str, dict[str, Any]]:
    """Each episode's record hash and summary, run exactly as ``npprl evaluate`` runs it."""
    from npprl.control.shield import shield_for
    from npprl.evaluation import suites
    from npprl.evaluation.run import run_suite

    plan = suites.episodes(suite, n, SEED)
    guard = shield_for(plan.heatup_rate_limit_c_per_h) if shield else None
    eps, _ = run_suite(controller, plan, SEED, guard, record=True)
    out = {}
    for e in eps:
        assert e.record is not None
        rec = np.ascontiguousarray(e.record, dtype=np.float64)
        f = e.final_info
        out[f"{controller}{'+shield' if shield else ''}/{suite}/{e.seed}"] = {
            "sha256": hashlib.sha256(rec.tobytes()).hexdigest(),
            "summary": [
                float(f["pressure_kgcm2"]),
                float(f["level_pct"]),
                float(f["temperature_c"]),
                float(e.episode_return),
                float(e.steps),
                *(float(x) for x in rec.sum(axis=0)),
            ],
        }
    return out


def compute() -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for case in CASES:
        out.update(run_case(*case))
    return out


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    return json.loads(DATA.read_text())  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def now() -> dict[str, dict[str, Any]]:
    return compute()


def test_every_case_is_stored(golden: dict[str, Any], now: dict[str, dict[str, Any]]) -> None:
    assert sorted(now) == sorted(golden["episodes"])


def test_episode_summaries_are_unchanged(
    golden: dict[str, Any], now: dict[str, dict[str, Any]]
) -> None:
    """Bit for bit under the stored fingerprint, to a measured tolerance elsewhere."""
    rtol = 0.0 if golden["fingerprint"] == fingerprint() else OTHER_FINGERPRINT_RTOL
    for key, stored in golden["episodes"].items():
        np.testing.assert_allclose(
            now[key]["summary"], stored["summary"], rtol=rtol, atol=0.0, err_msg=key
        )


def test_records_are_bit_for_bit_unchanged(
    golden: dict[str, Any], now: dict[str, dict[str, Any]]
) -> None:
    if golden["fingerprint"] != fingerprint():
        pytest.skip(
            f"hashes written with {golden['fingerprint']}, this is {fingerprint()}: "
            "bit-identical records are defined for the same libraries (summaries checked to "
            f"{OTHER_FINGERPRINT_RTOL:g})"
        )
    changed = [k for k, v in golden["episodes"].items() if now[k]["sha256"] != v["sha256"]]
    assert not changed, f"records changed (written on {golden['written_on']}): {changed}"


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    DATA.parent.mkdir(exist_ok=True)
    from npprl.bench.arithmetic import machine

    doc = {
        "seed": SEED,
        "fingerprint": fingerprint(),
        "written_on": machine(),
        "episodes": compute(),
    }
    DATA.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {DATA}: {len(doc['episodes'])} episodes")
