"""The console's HTTP and WebSocket API, valid and invalid input."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from npprl.agents.actor import ActorPolicy, GoalActor
from npprl.console.session import ConsoleSession
from npprl.envs.core import TRACE_COLUMNS
from tests.console.helpers import TOKEN, authorised


def _state(client: TestClient) -> dict[str, Any]:
    response = client.get("/api/state")
    assert response.status_code == 200
    return response.json()


def test_state_limits_and_openapi(client: TestClient) -> None:
    state = _state(client)
    assert state["time_s"] == 0.0 and state["mode"] == "pi" and state["agent_available"]
    limits = client.get("/api/limits").json()
    assert limits["level"] == [17.0, 99.0] and "cooldown-a" in limits["scenarios"]
    spec = client.get("/openapi.json").json()
    assert {
        "/api/targets",
        "/api/controller",
        "/api/manual",
        "/api/reset",
        "/api/record.csv",
    } <= set(spec["paths"])
    assert client.get("/").headers["content-type"].startswith("text/html")
    assert client.get("/static/app.js").status_code == 200


def test_targets_valid_and_refused(client: TestClient) -> None:
    ok = client.post("/api/targets", json={"pressure_kgcm2": 29.0, "level_pct": 55.0})
    assert ok.status_code == 200 and ok.json()["target"]["level_pct"] == 55.0
    before = _state(client)
    for body, message in [
        ({"level_pct": 150.0}, "level_pct = 150.0: allowed range is [19.0, 97.0]"),
        ({"pressure_kgcm2": 10.0}, "pressure_kgcm2 = 10.0 at"),
        ({"temperature_c": "hot"}, "valid number"),
        ({}, "at least one"),
        ({"pressure": 30.0}, "Extra inputs"),
    ]:
        response = client.post("/api/targets", json=body)
        assert response.status_code == 422, body
        assert message in str(response.json()["detail"]), response.json()
    nan = client.post(
        "/api/targets", content=b'{"level_pct": NaN}', headers={"content-type": "application/json"}
    )
    assert nan.status_code == 422
    after = _state(client)
    assert after["target"] == before["target"] and after["time_s"] == before["time_s"]


def test_controller_manual_speed_pause(client: TestClient) -> None:
    assert client.post("/api/controller", json={"mode": "agent"}).json()["mode"] == "agent"
    assert client.post("/api/controller", json={"mode": "boss"}).status_code == 422
    assert client.post("/api/controller", json={"mode": "manual"}).json()["mode"] == "manual"
    moved = client.post("/api/manual", json={"devices": [1.0, 0.0, 0.7, 0.2, 0.4]})
    assert moved.json()["setpoints"]["heater"] == 0.7
    stepped = client.post("/api/step", json={"minutes": 1}).json()
    assert stepped["devices"]["heater"] == pytest.approx(0.7)
    assert stepped["devices"]["charging"] > 0.9  # toggles at 3.76 %/s
    for body in ({"devices": [1.5, 0, 0, 0, 0]}, {"devices": [0.5] * 4}, {"devices": "up"}):
        assert client.post("/api/manual", json=body).status_code == 422
    assert client.post("/api/speed", json={"speed": "max"}).json()["speed"] == "max"
    assert client.post("/api/speed", json={"speed": "2"}).status_code == 422
    assert client.post("/api/pause", json={}).json()["paused"] is True
    assert client.post("/api/resume", json={}).json()["paused"] is False
    assert client.post("/api/step", json={"minutes": 0}).status_code == 422


def test_agent_refused_when_none_is_loaded(tmp_path: Path) -> None:
    session = ConsoleSession(None, mode="pi", workdir=tmp_path)
    with authorised(session) as client:
        response = client.post("/api/controller", json={"mode": "agent"})
        assert response.status_code == 422 and "no agent loaded" in response.json()["detail"]
    session.close()


def test_an_agent_that_observes_the_rate_limit_drives_the_console(tmp_path: Path) -> None:
    agent = ActorPolicy(
        GoalActor(14, [16]), {"observe_devices": True, "observe_rate_limit": True, "seed": 0}
    )
    session = ConsoleSession(agent, mode="agent", workdir=tmp_path)
    assert session.core.observation()["observation"].shape == (1, 14)
    assert session.advance(120) == 120  # two decisions of the agent, no shape error
    session.close()


def test_reset_and_scenarios(client: TestClient) -> None:
    client.post("/api/step", json={"minutes": 5})
    state = client.post("/api/reset", json={"initial_condition": "paper-90"}).json()
    assert state["time_s"] == 0.0 and state["values"]["level_pct"] == pytest.approx(90.0)
    steady = client.post(
        "/api/reset",
        json={
            "initial_condition": {
                "pressure_kgcm2": 33.0,
                "level_pct": 80.0,
                "temperature_c": 160.0,
                "steady": True,
            }
        },
    )
    assert steady.status_code == 200
    refused = client.post(
        "/api/reset",
        json={
            "initial_condition": {
                "pressure_kgcm2": 26.0,
                "level_pct": 50.0,
                "temperature_c": 80.0,
                "steady": True,
            }
        },
    )
    assert refused.status_code == 422 and "cannot be held" in refused.json()["detail"]
    assert client.post("/api/reset", json={"initial_condition": "paper-70"}).status_code == 422
    assert _state(client)["values"]["pressure_kgcm2"] == pytest.approx(33.0)  # untouched
    loaded = client.post("/api/scenario", json={"name": "cooldown-a"}).json()
    assert loaded["target"] == {"pressure_kgcm2": 25.0, "level_pct": 50.0, "temperature_c": 100.0}
    bad = client.post("/api/scenario", json={"name": "warmup"})
    assert bad.status_code == 422 and "cooldown-a" in bad.json()["detail"]


def test_operating_record_download(client: TestClient) -> None:
    client.post("/api/step", json={"minutes": 2})
    response = client.get("/api/record.csv")
    assert response.status_code == 200
    assert "attachment" in response.headers["content-disposition"]
    lines = response.text.strip().splitlines()
    assert lines[0].split(",") == list(TRACE_COLUMNS)
    assert len(lines) == 1 + 1 + 120


def test_serves_no_files_outside_its_assets(client: TestClient) -> None:
    for path in (
        "/static/../pyproject.toml",
        "/static/%2e%2e/%2e%2e/pyproject.toml",
        "/static/../../../../etc/passwd",
        "/etc/passwd",
        "/static/",
    ):
        assert client.get(path).status_code == 404, path


def _until(ws: Any, condition: Any, limit: int = 50) -> tuple[dict[str, Any], int]:
    """Messages until one satisfies ``condition``; that one and the trend points received."""
    points = 0
    for _ in range(limit):
        message = ws.receive_json()
        points += len(message["trend"]) if message["trend_from"] > 0 else 0
        if condition(message):
            return message, points
    raise AssertionError(f"no such message in {limit}")


def test_two_clients_see_the_same_session(client: TestClient) -> None:
    url = f"ws://127.0.0.1/ws?token={TOKEN}"
    with client.websocket_connect(url) as a, client.websocket_connect(url) as b:
        first_a, first_b = a.receive_json(), b.receive_json()
        assert first_a["time_s"] == first_b["time_s"]
        assert first_a["trend_from"] == 0 and len(first_a["trend"]) >= 1
        client.post("/api/step", json={"minutes": 3})
        next_a, points_a = _until(a, lambda m: m["time_s"] == 180.0)
        _, points_b = _until(b, lambda m: m["time_s"] == 180.0)
        assert next_a["trend_from"] > 0 and points_a == points_b == 18  # every 10 plant-s


def test_a_reconnecting_page_gets_only_what_it_lacks(client: TestClient) -> None:
    client.post("/api/step", json={"minutes": 5})
    state = client.get("/api/state").json()
    have, epoch = state["trend_length"], state["trend_epoch"]
    client.post("/api/step", json={"minutes": 1})
    url = f"ws://127.0.0.1/ws?token={TOKEN}&trend_from={have}&trend_epoch={epoch}"
    with client.websocket_connect(url) as ws:
        first = ws.receive_json()
        assert first["trend_from"] == have and len(first["trend"]) == 6
    client.post("/api/reset", json={"initial_condition": "paper-90"})
    with client.websocket_connect(url) as ws:  # an old epoch: the new trend whole
        first = ws.receive_json()
        assert first["trend_from"] == 0 and first["trend_epoch"] != epoch


def test_a_heatup_rate_limit_is_set_shown_refused_out_of_range_and_kept(
    client: TestClient, session: ConsoleSession
) -> None:
    assert _state(client)["heatup_rate_limit_c_per_h"] is None
    assert client.get("/api/limits").json()["heatup_rate_limit_c_per_h"] == [1.0, 200.0]
    ok = client.post("/api/rate-limit", json={"heatup_rate_limit_c_per_h": 28.0})
    assert ok.status_code == 200 and ok.json()["heatup_rate_limit_c_per_h"] == 28.0
    assert session.core.rate_limits[0] == 28.0 and session.pi.ramp is not None
    for body, message in [
        ({"heatup_rate_limit_c_per_h": 500.0}, "heatup_rate_limit_c_per_h = 500.0"),
        ({"heatup_rate_limit_c_per_h": 0.5}, "[1.0, 200.0]"),
        ({"heatup_rate_limit_c_per_h": "fast"}, "valid number"),
        ({}, "Field required"),
    ]:
        response = client.post("/api/rate-limit", json=body)
        assert response.status_code == 422, body
        assert message in str(response.json()["detail"]), response.json()
    assert _state(client)["heatup_rate_limit_c_per_h"] == 28.0  # the refusals changed nothing
    # the next episode keeps it; null lifts it
    client.post("/api/reset", json={"initial_condition": "paper-30"})
    assert _state(client)["heatup_rate_limit_c_per_h"] == 28.0
    assert (
        client.post("/api/rate-limit", json={"heatup_rate_limit_c_per_h": None}).json()[
            "heatup_rate_limit_c_per_h"
        ]
        is None
    )
    assert session.pi.ramp is None and np.isnan(session.core.rate_limits[0])
    # a scenario that carries a limit sets it
    state = client.post("/api/scenario", json={"name": "tech-spec-heatup"}).json()
    assert state["heatup_rate_limit_c_per_h"] == 28.0


def test_a_limit_the_last_hour_already_breaks_is_refused(session: ConsoleSession) -> None:
    session.reset({"pressure_kgcm2": 25.0, "level_pct": 50.0, "temperature_c": 120.0})
    session.set_target(temperature_c=170.0)
    session.advance(3600)
    rise = float(session.core.plant.temperature_rise_last_hour_c[0])
    assert rise > 2.0
    with pytest.raises(ValueError, match=f"rose {rise:.1f} °C in the last hour"):
        session.set_rate_limit(rise / 2)
    assert session.rate_limit is None
    session.set_rate_limit(rise + 5.0)
    assert session.rate_limit == rise + 5.0
