from __future__ import annotations

import pytest

from npprl.bench.plant import main, measure


def test_measure_counts_simulated_seconds() -> None:
    rate, valid = measure(4, seconds=120, substeps=1, repeat=1)
    assert rate > 1000.0
    assert 0.0 <= valid <= 1.0


def test_benchmark_prints_a_table(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--sizes", "1", "2", "--seconds", "120", "--repeat", "1"])
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("# npprl plant benchmark")
    assert out[2].split()[0] == "1" and out[3].split()[0] == "2"
