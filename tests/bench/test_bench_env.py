from __future__ import annotations

import pytest

from npprl.bench.env import main


def test_env_benchmark_prints_a_table(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--sizes", "2", "--steps", "60", "--repeat", "1"])
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("# npprl env benchmark")
    assert len(out) == 2 + 1 + 2
    assert all(float(line.split()[-2].replace(",", "")) > 0 for line in out[2:])
