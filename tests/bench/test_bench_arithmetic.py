from __future__ import annotations

import sys

import numpy as np
import pytest

from npprl.bench import arithmetic


def test_run_gives_the_command_the_settings_environment_and_its_exit_status(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("MKL_CBWR", raising=False)
    probe = "import os, sys; sys.exit(0 if os.environ.get('MKL_CBWR') == 'COMPATIBLE' else 3)"
    assert arithmetic.run_under("mkl-compatible", [sys.executable, "-c", probe]) == 0
    assert arithmetic.run_under("aten-default", [sys.executable, "-c", probe]) == 3
    assert arithmetic.run_under("all", [sys.executable, "-c", "raise SystemExit(7)"]) == 7


def test_every_setting_of_all_is_held() -> None:
    for name in ("mkl-compatible", "aten-default", "numpy-v2", "numba-generic", "libm-no-fma"):
        assert arithmetic.SETTINGS[name].items() <= arithmetic.SETTINGS["all"].items(), name


def test_bad_run_requests_say_what_is_allowed() -> None:
    with pytest.raises(SystemExit, match="--setting 'avx9'"):
        arithmetic.run_under("avx9", ["true"])
    with pytest.raises(SystemExit, match="give a command after --"):
        arithmetic.main(["run", "--"])
    with pytest.raises(SystemExit):
        arithmetic.main(["--sensitivity-seeds", "-1"])


def test_perturbed_moves_each_action_by_one_ulp() -> None:
    base = np.array([[0.25, -0.5, 1.0, -1.0, 0.0]], np.float32)
    moved = arithmetic.perturbed(lambda obs: base, seed=0)({})
    ulps = np.abs(moved.view(np.int32).astype(np.int64) - base.view(np.int32))
    assert moved.dtype == np.float32
    assert np.all((ulps == 1) | ((base == 0) & (np.abs(moved) < 1e-44)))


def test_digests_are_of_the_same_inputs_every_time() -> None:
    a = arithmetic.fixed_inputs(14, 8)
    b = arithmetic.fixed_inputs(14, 8)
    assert all(arithmetic.digest(a[k]) == arithmetic.digest(b[k]) for k in a)
    assert a["observation"].shape == (8, 14) and a["observation"].dtype == np.float32
