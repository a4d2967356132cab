"""The side-by-side benchmark reads each benchmark's table (the same formats as the docs)."""

from __future__ import annotations

import pytest

from npprl.bench.compare import main, parse_env, parse_plant, parse_train, table

PLANT = """# npprl plant benchmark: x86_64, 2 cores visible, one used; substeps=1
  plants      plant-s/s  x real time per plant  valid
       1        621,910                621,910   1.00
     256      1,356,864                  5,300   0.97
"""
ENV = """# npprl env benchmark: x86_64, 2 cores visible, one used; 720 agent steps per env
                   env     N  agent steps/s    plant-s/s
single (gymnasium.make)     1          2,309      138,561
  make_vec (gymnasium)    64         15,050      902,984
       HeatupVecEnv (SB3)    64         16,977    1,018,648
"""
TRAIN = """# npprl training benchmark: x86_64, 2 cores visible, torch threads=1, 100 updates
 preset  env steps/s  updates/s  train steps/s     env step (plant + MDP)   replay
   fast        2,847       68.2            226                         3%     4%
"""


def test_each_table_is_read() -> None:
    assert parse_plant(PLANT) == {
        "plant N=1 [plant-s/s]": 621_910.0,
        "plant N=256 [plant-s/s]": 1_356_864.0,
    }
    assert parse_env(ENV) == {
        "env gymnasium.make N=1 [agent steps/s]": 2_309.0,
        "env gymnasium N=64 [agent steps/s]": 15_050.0,
        "env SB3 N=64 [agent steps/s]": 16_977.0,
    }
    assert parse_train(TRAIN) == {
        "train fast [env steps/s]": 2_847.0,
        "train fast [updates/s]": 68.2,
        "train fast [train steps/s]": 226.0,
    }


def test_the_table_gives_the_ratio() -> None:
    text = table({"plant N=1 [plant-s/s]": (1_000_000.0, 1_100_000.0)}, "abc", "def")
    assert "| plant N=1 [plant-s/s] | 1,000,000.0 | 1,100,000.0 | 1.10 |" in text
    assert text.startswith("| measure | before (abc) | after (def) |")


def test_a_revision_that_is_not_a_commit_is_refused_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        main(["--before", "no-such-revision"])
    assert "--before 'no-such-revision': not a commit of" in capsys.readouterr().err
