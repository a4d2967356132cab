"""isolate.run's stop signals: a SIGTERM that comes while the command still ignores SIGINT
(its first seconds, before Ray Tune sets its handler) is held and passed on once it has one;
a second one while held kills it."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from npprl.sweep import isolate

# Starts with SIGINT ignored (isolate.run's doing), sets a handler after DELAY s, as Tune does.
LATE_HANDLER = """
import signal, sys, time
from pathlib import Path
out, delay = Path(sys.argv[1]), float(sys.argv[2])
assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
time.sleep(delay)
def stop(signum, frame):
    out.write_text("interrupted")
    sys.exit(7)
signal.signal(signal.SIGINT, stop)
out.write_text("handler set")
time.sleep(30)
"""


def _signal_self_after(seconds: float, times: int = 1) -> None:
    def send() -> None:
        for _ in range(times):
            time.sleep(seconds)
            os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=send, daemon=True).start()


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs /proc")
@pytest.mark.timeout(60)
def test_a_stop_before_the_command_has_a_handler_is_held_until_it_has(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", LATE_HANDLER, str(out), "1.5"]
    _signal_self_after(0.5)  # while the command still ignores SIGINT
    start = time.monotonic()
    code = isolate.run(cmd, dict(os.environ), wrapped=False, poll_s=0.1)
    assert code == 7, code  # it stopped through its own handler ...
    assert out.read_text() == "interrupted"
    assert 1.5 <= time.monotonic() - start < 10  # ... once it had one, not after its sleep
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers given back


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs /proc")
@pytest.mark.timeout(60)
def test_a_second_stop_while_one_is_held_kills_the_command(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", LATE_HANDLER, str(out), "20"]
    _signal_self_after(0.5, times=2)
    start = time.monotonic()
    code = isolate.run(cmd, dict(os.environ), wrapped=False, poll_s=0.1)
    assert code == -signal.SIGKILL
    assert time.monotonic() - start < 10
    assert not out.exists()


def test_catches_reads_the_handler_table() -> None:
    before = signal.signal(signal.SIGUSR1, lambda *_: None)
    try:
        assert isolate.catches(os.getpid(), signal.SIGUSR1) is True
        signal.signal(signal.SIGUSR1, signal.SIG_IGN)
        assert isolate.catches(os.getpid(), signal.SIGUSR1) is False
    finally:
        signal.signal(signal.SIGUSR1, before)
    assert isolate.catches(2**22 + 12345, signal.SIGINT) is None  # no such process
