"""The plant benchmark on a fake clock: what it counts and what its table says, not how fast
this machine is."""

from __future__ import annotations

import itertools
import re
import types
from collections.abc import Callable

import pytest

from npprl.bench import plant as bench
from npprl.plant import Plant

Clock = Callable[..., None]


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Clock:
    """``clock(d1, d2, ...)``: the benchmark's timed runs take d1, d2, ... wall-seconds."""

    def set_durations(*durations: float) -> None:
        ends = list(itertools.accumulate(durations))
        readings = iter(t for end, d in zip(ends, durations, strict=True) for t in (end - d, end))
        fake = types.SimpleNamespace(perf_counter=lambda: next(readings))
        monkeypatch.setattr(bench, "time", fake)

    return set_durations


def test_rate_is_the_plant_seconds_simulated_per_wall_second(clock: Clock) -> None:
    clock(2.0)
    rate, valid = bench.measure(4, seconds=120, substeps=1, repeat=1)
    assert valid == 1.0
    assert rate == 4 * 120 / 2.0


def test_the_best_of_the_repeats_is_reported(clock: Clock) -> None:
    clock(4.0, 1.0, 2.0)
    rate, _ = bench.measure(3, seconds=120, substeps=1, repeat=3)
    assert rate == 3 * 120 / 1.0


def test_a_plant_frozen_outside_the_model_adds_no_seconds(clock: Clock) -> None:
    """16 plants, 30 min of the benchmark's random setpoints: one 90%-level plant fills solid
    before the end; only the seconds it ran count."""
    clock(1.0)
    n, seconds = 16, 1800
    rate, valid = bench.measure(n, seconds=seconds, substeps=1, repeat=1)
    assert valid < 1.0, "every plant stayed valid: the case no longer tests freezing"
    assert n * valid * seconds < rate < n * seconds


def test_the_table_has_a_row_per_size_in_its_columns(
    clock: Clock, capsys: pytest.CaptureFixture[str]
) -> None:
    clock(*[2.0] * 4)  # two sizes, two repeats each
    bench.main(["--sizes", "1", "3", "--seconds", "120", "--repeat", "2"])
    header, columns, *rows = capsys.readouterr().out.splitlines()
    assert header.startswith("# npprl plant benchmark")
    assert f"substeps={Plant().substeps}," in header  # the Plant default when not given
    assert "120 plant-s per plant per run, best of 2" in header
    assert re.split(r"\s{2,}", columns.strip()) == [
        "plants",
        "plant-s/s",
        "x real time per plant",
        "valid",
    ]
    parsed = [[float(cell.replace(",", "")) for cell in row.split()] for row in rows]
    assert parsed == [[1, 60, 60, 1.0], [3, 180, 60, 1.0]]
