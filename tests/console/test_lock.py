"""The session's lock hands itself over in order: a long step cannot starve a reader."""

from __future__ import annotations

import threading
import time

import pytest

from npprl.console.session import FairLock


def test_a_waiting_thread_gets_the_lock_before_the_releaser_takes_it_again() -> None:
    lock = FairLock()
    order: list[str] = []
    lock.acquire()
    reader = threading.Thread(
        target=lambda: (lock.acquire(), order.append("reader"), lock.release())
    )
    reader.start()
    deadline = time.monotonic() + 5.0
    while not lock._queue and time.monotonic() < deadline:  # the reader is waiting
        time.sleep(0.001)
    lock.release()
    with lock:  # asks again at once, as advance() does after each plant minute
        order.append("releaser")
    reader.join(timeout=5.0)
    assert order == ["reader", "releaser"]


def test_it_is_reentrant_and_only_its_holder_releases_it() -> None:
    lock = FairLock()
    with lock, lock:
        assert lock._depth == 2
    assert lock._owner is None
    lock.acquire()
    failed: list[BaseException] = []

    def other() -> None:
        try:
            lock.release()
        except RuntimeError as exc:
            failed.append(exc)

    thread = threading.Thread(target=other)
    thread.start()
    thread.join(timeout=5.0)
    lock.release()
    assert failed and "does not hold" in str(failed[0])
    with pytest.raises(RuntimeError, match="does not hold"):
        lock.release()
