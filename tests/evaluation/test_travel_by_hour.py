"""Device travel by hour, from operating records (scripts.travel_by_hour)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scripts import travel_by_hour as tbh

from npprl.evaluation.run import evaluate
from npprl.plant import DEVICES


def test_the_hours_add_up_to_the_episodes_travel(tmp_path: Path) -> None:
    result = evaluate("pi", "table1", 2, seed=20_000_000, records=tmp_path / "rec")
    by_hour, n = tbh.travel_by_hour(tmp_path / "rec")
    assert n == 2 and by_hour.shape == (6, len(DEVICES))  # 6 h episodes, one row per hour
    mean = result["metrics"]["device_travel_mean"]
    np.testing.assert_allclose(by_hour.sum(axis=0), [mean[d] for d in DEVICES], atol=1e-9)
    assert by_hour[0].sum() > 0.0
    text = tbh.table("pi", by_hour, n)
    assert "| 0–1 h |" in text and "| 5–6 h |" in text and "(2 episodes)" in text
    # the side-by-side figure of one episode, and the rise it draws is the record's
    record = tbh.read_record(tbh.record_files(tmp_path / "rec")[1])
    assert record.shape == (21_601, 17) and record[0, 0] == 0.0
    png = tmp_path / "episode.png"
    args = [str(tmp_path / "rec")] * 2 + ["--plot", str(png), "--episode", "20000001"]
    assert tbh.main(args) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert tbh.main([str(tmp_path / "rec"), "--plot", str(png), "--episode", "7"]) == 2


def test_what_is_not_a_record_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert tbh.main([str(tmp_path)]) == 2
    assert "no operating records" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # an unwritable figure is refused before any work
        tbh.main([str(tmp_path), "--plot", str(tmp_path)])
    assert "--plot" in capsys.readouterr().err
    (tmp_path / "bad.csv").write_text("time_s,pressure\n0,1\n")
    with pytest.raises(ValueError, match=r"bad.csv: not an npprl operating record"):
        tbh.travel_by_hour(tmp_path)
