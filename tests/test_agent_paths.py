"""One agent, every path: the shipped agent acts the same in evaluation, in ``predict`` on
its own environment, as an ONNX file, in the console, in its explanations and behind the
shield, on the same tech-spec episodes (a heat-up-rate limit, so that its temperature ramp
acts)."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from npprl.agent import Agent
from npprl.agents import load_pretrained
from npprl.console.session import ConsoleSession
from npprl.control.shield import shield_for
from npprl.control.shield_env import ShieldWrapper
from npprl.deploy import load_onnx_pretrained
from npprl.envs import mdp
from npprl.envs.core import TRACE_COLUMNS
from npprl.evaluation import controllers, suites
from npprl.evaluation.run import run_suite
from npprl.explain.attribution import attribute
from npprl.plant import SNAPSHOTS
from npprl.plant.limits import TECH_SPEC_HEATUP_RATE_C_PER_H
from npprl.protocol import EVALUATION_SEED
from tests.tolerances import ACTION_ATOL

pytestmark = pytest.mark.slow

LIMIT = TECH_SPEC_HEATUP_RATE_C_PER_H
SEEDS = [EVALUATION_SEED, EVALUATION_SEED + 1]
CONSOLE_H = 3
"""Plant hours the console runs (the ramp acts through them: from 110-150 °C at 24 °C/h)."""
PLANT = slice(0, TRACE_COLUMNS.index("target_temperature_c") + 1)
"""The record's plant columns: time, P, V, T, device positions, targets."""


def plan() -> suites.SuiteEpisodes:
    """Two tech-spec heat-ups, their starts and targets explicit (the console needs them)."""
    sampler = mdp.TargetSampler()
    options = [
        {
            "initial_condition": list(SNAPSHOTS)[k],
            "target": sampler.sample(np.random.default_rng([EVALUATION_SEED, k])),
            "heatup_rate_limit_c_per_h": LIMIT,
        }
        for k in range(len(SEEDS))
    ]
    return suites.SuiteEpisodes(SEEDS, options, heatup_rate_limit_c_per_h=LIMIT)


@functools.cache
def evaluated(shielded: bool = False) -> list[NDArray[np.float64]]:
    """The records of ``npprl evaluate``'s path (``run_suite``), run once per test session
    (the tests only read them)."""
    guard = shield_for(LIMIT) if shielded else None
    spec = controllers.make("pretrained", EVALUATION_SEED, LIMIT)
    eps, _ = run_suite(spec, plan(), EVALUATION_SEED, guard, record=True)
    return [e.record for e in eps if e.record is not None]


def stepped(
    agent: Agent, k: int, shielded: bool = False, onnx: Agent | None = None
) -> dict[str, Any]:
    """Episode k by ``predict`` on ``agent.make_env()`` (behind ``ShieldWrapper``): its
    record, the actions, the goals the agent was given, and on the same observations the
    actions of ``onnx`` (bound to the same plants) and those the explanations explain."""
    p = plan()
    env = agent.make_env()
    if shielded:
        env = ShieldWrapper(env, shield_for(LIMIT))
    if onnx is not None:
        onnx.bind_env(env)
    obs, _ = env.reset(seed=p.seeds[k], options=p.options[k])
    core = env.unwrapped.core  # type: ignore[attr-defined]
    core.trace = []
    rows = [core.trace_rows()[0]]
    out: dict[str, list[Any]] = {"actions": [], "onnx": [], "explained": [], "ramped": []}
    done = False
    while not done:
        seen = agent.inputs(obs)["desired_goal"][0]
        out["ramped"].append(not np.array_equal(seen, obs["desired_goal"]))
        if onnx is not None:
            out["onnx"].append(onnx.predict(obs)[0])
        if len(out["actions"]) % 90 == 0:
            out["explained"].append(attribute(agent, obs, steps=32).actions[0])
        action, _ = agent.predict(obs)
        out["actions"].append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        rows.extend(core.trace[0])
        done = terminated or truncated
    return {"record": np.array(rows), **{key: np.array(v) for key, v in out.items()}}


def test_evaluation_predict_onnx_and_explain_act_alike() -> None:
    records = evaluated()
    agent = load_pretrained()
    for k, record in enumerate(records):
        run = stepped(agent, k, onnx=load_onnx_pretrained())
        np.testing.assert_array_equal(run["record"], record)  # bit for bit
        np.testing.assert_allclose(run["onnx"], run["actions"], rtol=0, atol=ACTION_ATOL)
        explained = run["actions"][::90][: len(run["explained"])]
        np.testing.assert_allclose(run["explained"], explained, rtol=0, atol=ACTION_ATOL)
        assert run["ramped"].sum() > 30, "the goal was never ramped: this tests no ramp"


def test_the_shield_wrapper_and_shielded_evaluation_act_alike() -> None:
    records = evaluated(shielded=True)
    agent = load_pretrained()
    for k, record in enumerate(records):
        np.testing.assert_array_equal(stepped(agent, k, shielded=True)["record"], record)


def console_record(agent: Agent, k: int, limit: float | None) -> NDArray[np.float64]:
    p = plan()
    session = ConsoleSession(agent, mode="agent", seed=p.seeds[k], heatup_rate_limit_c_per_h=limit)
    try:
        session.set_shield(False)
        options = dict(p.options[k])
        session.seed = p.seeds[k]  # the episode's seed (the session's first reset used one)
        session.reset(options.pop("initial_condition"), options.pop("target"))
        assert session.state()["heatup_rate_limit_c_per_h"] == limit
        session.advance(CONSOLE_H * 3600)
        assert session.record is not None
        session.record.flush()
        rows = np.fromfile(session.record.path, dtype=np.float64)
        return rows.reshape(-1, len(TRACE_COLUMNS))
    finally:
        session.close()


def test_the_console_runs_the_agent_with_its_ramp_under_a_limit() -> None:
    records = evaluated()
    agent = load_pretrained()
    for k, record in enumerate(records):
        console = console_record(agent, k, LIMIT)
        n = CONSOLE_H * 3600 + 1
        assert len(console) == n and len(record) >= n
        np.testing.assert_array_equal(console[:, PLANT], record[:n, PLANT])
    # without its ramp the agent heats otherwise: the record above is the ramp's doing
    plain = console_record(agent.replace(temperature_ramp=None), 0, LIMIT)
    assert not np.array_equal(plain[:, PLANT], records[0][: len(plain), PLANT])
