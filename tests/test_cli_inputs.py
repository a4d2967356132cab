"""Every bad CLI input ends in one line that says what was wrong, before any work starts:
a bounded fuzz run of the command matrix (in-process, so a traceback fails the test)."""

from __future__ import annotations

import pickle
import time
from pathlib import Path
from typing import Any

import pytest
import torch as th

from npprl import cli
from npprl.agents.pretrained import pretrained_dir


class Payload:
    """Unpickling this creates a file: proof that a read ran code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (open, (str(self.marker), "w"))


def _actor(folder: Path, *, pt: bytes | None = None, card: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    source = pretrained_dir()
    (folder / "actor.pt").write_bytes(pt if pt is not None else (source / "actor.pt").read_bytes())
    (folder / "actor.json").write_text(
        card if card is not None else (source / "actor.json").read_text()
    )
    return folder


def _matrix(tmp: Path) -> list[tuple[list[str], str]]:
    marker = tmp / "ran-code"
    good = (pretrained_dir() / "actor.pt").read_bytes()
    evil_pt = tmp / "evil.pt"
    th.save({"latent.0.weight": Payload(marker)}, evil_pt)
    actors = {
        "truncated": _actor(tmp / "truncated", pt=good[: len(good) // 2]),
        "malicious": _actor(tmp / "malicious", pt=evil_pt.read_bytes()),
        "pickle": _actor(tmp / "pickle", pt=pickle.dumps(Payload(marker))),
        "empty": _actor(tmp / "empty", pt=b""),
        "card-json": _actor(tmp / "card-json", card="{not json"),
        "card-keys": _actor(tmp / "card-keys", card='{"hidden": [128, 128]}'),
        "card-types": _actor(
            tmp / "card-types", card='{"observation_dim": "x", "hidden": [], "observe_devices": 1}'
        ),
        "card-shape": _actor(
            tmp / "card-shape",
            card='{"observation_dim": 13, "hidden": [7], "observe_devices": true}',
        ),
        # would allocate 8 x 10^18 bytes if the card were believed before the weights
        "card-huge": _actor(
            tmp / "card-huge",
            card='{"observation_dim": 13, "hidden": [1000000000, 1000000000], '
            '"observe_devices": true}',
        ),
    }
    a_file = tmp / "a-file.txt"
    a_file.write_text("not a folder")
    run = tmp / "not-a-run"
    run.mkdir()
    out = str(tmp / "out")
    cases: list[tuple[list[str], str]] = []
    for name, folder in actors.items():
        expect = "actor.json" if name.startswith("card") else "actor.pt"
        cases += [
            (["evaluate", "--controller", str(folder), "--episodes", "1"], expect),
            (["console", "--controller", str(folder)], expect),
        ]
        report_run = tmp / f"run-{name}"
        for required in ("config.toml", "progress.csv"):
            (report_run / required).parent.mkdir(parents=True, exist_ok=True)
            (report_run / required).write_text("")
        (report_run / "actor").mkdir(exist_ok=True)
        for f in ("actor.pt", "actor.json"):
            (report_run / "actor" / f).write_bytes((folder / f).read_bytes())
        cases.append((["report", str(report_run)], expect))
        cases.append((["export", str(folder), "--onnx", str(tmp / f"{name}.onnx")], expect))
        cases.append((["explain", str(folder), "--out", str(tmp / f"{name}.png")], expect))
    cases += [
        (["evaluate", "--controller", "nope"], "controller 'nope'"),
        (["evaluate", "--suite", "nope"], "unknown suite"),
        (["evaluate", "--episodes", "0"], "need an integer >= 1"),
        (["evaluate", "--episodes", "x"], "need an integer >= 1"),
        (["evaluate", "--json", str(a_file / "r.json"), "--episodes", "1"], "--json"),
        (["evaluate", "--json", str(tmp), "--episodes", "1"], "is a folder"),
        (["evaluate", "--records", str(a_file), "--episodes", "1"], "--records"),
        (["evaluate", "--records", str(a_file / "r"), "--episodes", "1"], "--records"),
        (["report", str(run)], "not an npprl train run folder"),
        (["report", str(tmp / "missing")], "missing"),
        (
            [
                "report",
                str(actors["truncated"].parent / "run-truncated"),
                "--out",
                str(a_file / "x"),
            ],
            "--out",
        ),
        (["export", str(tmp / "missing"), "--onnx", str(tmp / "x.onnx")], "no actor.json"),
        (["export", "pretrained:nope", "--onnx", str(tmp / "x.onnx")], "no pretrained agent"),
        (["export", "pretrained", "--onnx", str(tmp)], "is a folder"),
        (["export", "pretrained", "--onnx", str(a_file / "x.onnx")], "--onnx"),
        (["export", "pretrained"], "--onnx"),
        (["explain", "pretrained", "--suite", "nope", "--out", out], "unknown suite 'nope'"),
        (["explain", "pretrained", "--out", str(tmp)], "is a folder"),
        (["explain", "pretrained", "--out", str(a_file / "x.png")], "--out"),
        (["explain", "pretrained", "--episode", "-1", "--out", out], "episode = -1"),
        (["explain", "pretrained", "--steps", "0", "--out", out], "need an integer >= 1"),
        (["explain", "pretrained"], "--out"),
        (["explain", str(tmp / "missing"), "--out", out], "no actor.json"),
        (["fit-values", str(run)], "not an npprl train run folder"),
        (["fit-values", str(run), "--episodes", "1"], "need at least 2"),
        (["console", "--port", "70000"], "port number"),
        (["console", "--port", "-1"], "port number"),
        (["console", "--port", "http"], "port number"),
        (["console", "--controller", str(tmp / "missing")], "no actor.json"),
        (
            ["console", "--controller", "pi", "--no-agent", "--audit-log", str(a_file / "a")],
            "--audit-log",
        ),
        (["train", "--out", out, "--preset", "nope"], "unknown preset 'nope'"),
        (["train", "--out", out, "--threads", "0"], "need an integer >= 1"),
        (["train", "--out", out, "--test-episodes", "0"], "need an integer >= 1"),
        (["train", "--out", out, "--actor-net"], "--actor-net: expected at least one"),
        (["train", "--out", out, "--actor-net", "0"], "actor_net"),
        (["train", "--out", out, "--critic-net", "5.5"], "invalid int value: '5.5'"),
        (["train", "--out", out, "--ent-coef", "5"], "ent_coef"),
        (["train", "--out", out, "--observe-devices", "yes"], "unrecognized arguments: yes"),
        (["train", "--out", out, "--gamma", "x"], "--gamma: invalid float value: 'x'"),
        (["train", "--out", out, "--learning-rate", "nan"], "learning_rate"),
        (["train", "--out", out, "--gama", "0.9"], "unrecognized arguments: --gama"),
        (["train", "--out", out, "--critic", "cnn"], "invalid choice: 'cnn'"),
        (["train", "--out", out, "--timesteps", "0"], "total_timesteps"),
        (["train", "--out", out, "--n-envs", "0"], "n_envs"),
        (["train", "--out", out, "--checkpoint-every-min", "0"], "minutes > 0"),
        (["train", "--out", out, "--resume"], "no checkpoint"),
        (["train", "--out", out, "--resume", "--overwrite"], "choose one"),
        (["train", "--out", str(a_file)], "is a file"),
        (["train", "--out", str(a_file / "run")], "cannot write"),
        (["nope"], "invalid choice"),
    ]
    return cases


def test_bad_cli_inputs_end_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _matrix(tmp_path)
    assert len(cases) >= 46
    for argv, expected in cases:
        started = time.monotonic()
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # argparse
            code = int(exc.code or 0)
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 2, (argv, code, captured)
        assert err and expected in err[-1], (argv, err)
        assert err[-1].startswith("npprl"), (argv, err)
        assert len(err) == 1 and "Traceback" not in captured.err, (argv, err)
        assert time.monotonic() - started < 30, argv  # refused before the work
    assert not (tmp_path / "ran-code").exists()  # no file read ran code
    assert not (tmp_path / "out").exists()  # nothing was written for a refused command


def test_overwrite_checks_every_entry_of_a_run_folder(tmp_path: Path) -> None:
    from npprl.agents import presets
    from npprl.agents.training import _config_toml

    def run(extra: str | None = None, folder: bool = False) -> Path:
        out = tmp_path / f"run-{extra}-{folder}"
        (out / "checkpoints").mkdir(parents=True)
        (out / "config.toml").write_text(_config_toml(presets.FAST, 0, ["npprl", "train"]))
        for name in ("checkpoints/last.zip", "checkpoints/last.tmp.zip", "progress.csv"):
            (out / name).write_text("")
        (out / "tensorboard" / "sac_1").mkdir(parents=True)
        (out / "tensorboard" / "sac_1" / "events.out.tfevents.1.host").write_text("")
        (out / "evaluation").mkdir()
        (out / "evaluation" / "paper-heatup.json").write_text("{}")
        if extra is not None:
            target = out / extra
            target.parent.mkdir(parents=True, exist_ok=True)
            if folder:
                target.mkdir()
                (target / "mine.txt").write_text("mine")
            else:
                target.write_text("mine")
        return out

    plain = run()
    cli.clear_run_folder(plain)  # npprl's own files, old and new
    assert not plain.exists()
    for extra, folder in (
        ("notes.txt", False),
        ("checkpoints/notes.txt", False),
        ("checkpoints/last.pt", True),
        ("actor/extra.bin", False),
        ("tensorboard/sac_1/notes.txt", False),
        ("evaluation/data", True),
        ("validation.csv", True),
    ):
        out = run(extra, folder)
        with pytest.raises(cli.CliError, match="did not write"):
            cli.clear_run_folder(out)
        assert (out / extra).exists(), extra


@pytest.mark.parametrize(("env", "expected"), [(None, 1), ("2", 2)])
def test_train_thread_default_is_one_unless_npprl_threads_says(
    env: str | None, expected: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One torch thread by default (docs/benchmarks.md: a second gains little here and
    collapses beside a busy process); NPPRL_THREADS and --threads override it."""
    import npprl.agents.training as training

    seen: list[int] = []

    def fake_train(*args: Any, **kwargs: Any) -> dict[str, Any]:
        seen.append(th.get_num_threads())
        return {"interrupted": True, "timesteps": 0}

    before = th.get_num_threads()
    monkeypatch.setattr(training, "train", fake_train)
    if env is None:
        monkeypatch.delenv("NPPRL_THREADS", raising=False)
    else:
        monkeypatch.setenv("NPPRL_THREADS", env)
    try:
        assert cli.main(["train", "--out", str(tmp_path / "run")]) == 130
        assert cli.main(["train", "--out", str(tmp_path / "run2"), "--threads", "2"]) == 130
    finally:
        th.set_num_threads(before)
    assert seen == [expected, 2]
