"""Run a command in private network and process namespaces: loopback is the only interface,
and every process it starts ends when it does.

Ray's servers (GCS, raylets, workers, the client server) listen on every interface of the
machine, whatever ``--node-ip-address`` says (Ray 2.61; a local ``ray.init`` also turns
127.0.0.1 into the machine's address). A sweep on one machine needs no network, so
``npprl sweep`` without ``--address`` runs Ray inside a new user and network namespace
(``unshare``, Linux): every port Ray opens is reachable from this namespace's loopback
only. The command is the first process of a new PID namespace too, so when it ends (or is
killed), the kernel ends every Ray process it left: nothing outlives a sweep. Where
namespaces are not available, the caller says so and runs Ray on the machine's interfaces.

    python -m npprl.sweep.isolate COMMAND [ARG ...]   (run by ``unshare``, see UNSHARE)
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path
from types import FrameType

UNSHARE = ("-r", "-n", "-p", "-f", "--mount-proc", "--kill-child")
"""A user namespace (no privileges needed), a network namespace, a PID namespace whose first
process is the command (its /proc mounted), killed if ``unshare`` itself is."""
ENV_FLAG = "NPPRL_NETNS"
"""Set (to 1) in the environment of a command this module runs isolated."""
_SIOCGIFFLAGS, _SIOCSIFFLAGS, _IFF_UP = 0x8913, 0x8914, 0x1


def loopback_up() -> None:
    """Bring ``lo`` up (a new network namespace starts with it down)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        request = struct.pack("16sh", b"lo", 0)
        flags = struct.unpack("16sh", fcntl.ioctl(s, _SIOCGIFFLAGS, request))[1]
        fcntl.ioctl(s, _SIOCSIFFLAGS, struct.pack("16sh", b"lo", flags | _IFF_UP))


def isolated() -> bool:
    """True inside a namespace this module set up."""
    return os.environ.get(ENV_FLAG) == "1"


def command(cmd: list[str]) -> list[str] | None:
    """``cmd`` wrapped to run in private loopback-only network and PID namespaces, or None
    where this machine cannot make them (not Linux, no ``unshare``, namespaces disabled)."""
    unshare = shutil.which("unshare")
    if not sys.platform.startswith("linux") or unshare is None:
        return None
    wrap = [unshare, *UNSHARE, sys.executable, "-m", "npprl.sweep.isolate"]
    probe = subprocess.run(
        [*wrap, "true"],
        capture_output=True,
        timeout=30,
        check=False,
    )
    if probe.returncode != 0:
        return None
    return [*wrap, *cmd]


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
"""Signals that stop a command run by ``run``: passed on to it as SIGINT, its Ctrl-C."""


def namespace_init(pid: int) -> int | None:
    """The command ``unshare`` (process ``pid``) forked: the first process of its PID
    namespace, as this namespace numbers it; None if there is none (yet, or any more)."""
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return None
    return int(children[0]) if children else None


def catches(pid: int, signum: int) -> bool | None:
    """Whether process ``pid`` has a handler of its own for ``signum`` (its ``SigCgt`` in
    /proc); None where that cannot be read (no such process, no /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except (OSError, ValueError):
        pass
    return None


def run(cmd: list[str], env: dict[str, str], wrapped: bool, poll_s: float = 0.25) -> int:
    """Run ``cmd`` (``wrapped``: by ``command``) to its end and return its exit status.

    Ctrl-C at a terminal reaches every process of its group, the command's included: the
    command starts with SIGINT ignored, and so do the processes it starts (Ray's servers,
    which must outlive a Ctrl-C), until it sets a handler of its own (Ray Tune does, to stop
    a sweep cleanly). SIGTERM or SIGHUP sent to this process alone (``kill PID``, a
    scheduler stopping a job, a closed terminal) would leave the command running: they reach
    it as SIGINT, so it stops as at Ctrl-C (a sweep saves what it had; ``--resume`` goes on).
    A stop that comes while the command still ignores SIGINT (its first seconds, before Tune
    is up) is held and passed on as soon as it has a handler; a second stop while one is
    held kills it (wrapped: the whole namespace). ``unshare`` blocks both signals, so a
    wrapped command is signalled directly; if it cannot be found, ``unshare`` is killed and
    ``--kill-child`` ends the namespace.
    """
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, *STOP_SIGNALS)}
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # before the command starts: it inherits this
    proc = subprocess.Popen(cmd, env=env)
    held = False

    def target() -> int | None:
        return namespace_init(proc.pid) if wrapped else proc.pid

    def interrupt() -> bool:
        """SIGINT to the command if it would act on it; False if it still ignores it."""
        pid = target()
        try:
            if pid is None:
                proc.kill()
            elif catches(pid, signal.SIGINT) is False:
                return False
            else:
                os.kill(pid, signal.SIGINT)
        except ProcessLookupError:
            pass  # it has just ended
        return True

    def forward(signum: int, frame: FrameType | None) -> None:
        nonlocal held
        if held:
            proc.kill()
        else:
            held = not interrupt()

    for s in STOP_SIGNALS:
        signal.signal(s, forward)
    try:
        while True:
            try:
                return proc.wait(timeout=poll_s)
            except subprocess.TimeoutExpired:
                if held:
                    held = not interrupt()
    finally:
        for s, h in previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m npprl.sweep.isolate COMMAND [ARG ...]", file=sys.stderr)
        return 2
    loopback_up()
    os.environ[ENV_FLAG] = "1"
    os.execvp(argv[0], argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
