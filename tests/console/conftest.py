from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from npprl.console.session import ConsoleSession
from tests.console.helpers import authorised, serve, tiny_agent


@pytest.fixture
def session(tmp_path: Path) -> Iterator[ConsoleSession]:
    s = ConsoleSession(tiny_agent(), mode="pi", workdir=tmp_path / "console")
    yield s
    s.close()


@pytest.fixture
def client(session: ConsoleSession) -> Iterator[TestClient]:
    with authorised(session) as c:
        yield c


@pytest.fixture
def live_server(tmp_path: Path) -> Iterator[str]:
    with serve(ConsoleSession(tiny_agent(), mode="pi", workdir=tmp_path / "live")) as url:
        yield url
