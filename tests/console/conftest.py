from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import pytest
import uvicorn
from fastapi.testclient import TestClient

from npprl.agents.actor import ActorPolicy, GoalActor
from npprl.console.server import create_app
from npprl.console.session import ConsoleSession


def tiny_agent() -> ActorPolicy:
    """An untrained actor with the right shapes: the console's contract, not its skill."""
    return ActorPolicy(GoalActor(13, [16]), {"observe_devices": True, "seed": 0})


@pytest.fixture
def session() -> ConsoleSession:
    return ConsoleSession(tiny_agent(), mode="pi")


@pytest.fixture
def client(session: ConsoleSession) -> Iterator[TestClient]:
    with TestClient(create_app(session, run=False)) as c:
        yield c


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def live_server() -> Iterator[str]:
    """A real uvicorn server on loopback, its runner advancing time."""
    port = free_port()
    config = uvicorn.Config(
        create_app(ConsoleSession(tiny_agent(), mode="pi")),
        host="127.0.0.1",
        port=port,
        log_level="error",
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.time() + 30
    while not server.started and time.time() < deadline:
        time.sleep(0.05)
    assert server.started, "console server did not start"
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=10)
