from __future__ import annotations

import pytest

from npprl.bench.control import lookahead_rate, main


def test_lookahead_rate_counts_plant_seconds() -> None:
    assert lookahead_rate(2, 3, repeat=1) > 1000.0


def test_benchmark_prints_the_three_tables(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--batches", "2", "--candidates", "2", "--max-steps", "6"])
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("# npprl control benchmark")
    assert out[1].startswith("## lookahead") and out[3].split()[:2] == ["1", "2"]
    mpc = out[out.index(next(line for line in out if line.startswith("## MPC"))) + 2].split()
    assert mpc[0] == "2" and float(mpc[1].replace(",", "")) > 0
    head = next(line for line in out if line.startswith("## the shipped agent"))
    agent = out[out.index(head) + 2].split()
    assert agent[:2] == ["2", "on"] and agent[3] == "us" and agent[-1].endswith("x")
    assert float(agent[-1].rstrip("x").replace(",", "")) > 1.0  # the MPC costs more
    assert out[out.index(head) + 3].split()[:2] == ["2", "off"]  # and without the interlock
