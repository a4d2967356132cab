"""Golden traces: fixed seeds of every suite, run by the PI and the shipped agent (and one
episode each of the MPC and of random actions through the shield), their per-second operating
records hashed. A refactoring that changes nothing a user sees leaves every hash as it is.

Two checks, because floating-point results are only bit-identical on the same arithmetic:

- on every machine, a summary of each episode (final P, V, T, return, steps, the record's
  column sums) equals the stored one to 1e-9 relative: a behaviour change fails it anywhere;
- where the machine's fingerprint (LLVM's host CPU, NumPy, Numba, Python) equals the one the
  hashes were written on, every record's SHA-256 equals the stored one: bit for bit.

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

pytestmark = pytest.mark.slow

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


def fingerprint() -> dict[str, str]:
    import llvmlite.binding
    import numba

    return {
        "cpu": str(llvmlite.binding.get_host_cpu_name()),
        "machine": platform.machine(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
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
    for key, stored in golden["episodes"].items():
        np.testing.assert_allclose(
            now[key]["summary"], stored["summary"], rtol=1e-9, atol=1e-9, err_msg=key
        )


def test_records_are_bit_for_bit_unchanged(
    golden: dict[str, Any], now: dict[str, dict[str, Any]]
) -> None:
    if golden["fingerprint"] != fingerprint():
        pytest.skip(
            f"hashes written on {golden['fingerprint']}, this is {fingerprint()}: bit-identical "
            "floats are only defined on the same arithmetic (the summaries are checked)"
        )
    changed = [k for k, v in golden["episodes"].items() if now[k]["sha256"] != v["sha256"]]
    assert not changed, f"records changed: {changed}"


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    DATA.parent.mkdir(exist_ok=True)
    doc = {"seed": SEED, "fingerprint": fingerprint(), "episodes": compute()}
    DATA.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {DATA}: {len(doc['episodes'])} episodes")
