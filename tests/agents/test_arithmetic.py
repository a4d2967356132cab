"""The agent acts in a fixed-order arithmetic: the same bits on every machine and batch.

``make test`` runs this module (marked ``arithmetic``) a second time with every library
held to its baseline code path (``python -m npprl.bench.arithmetic run``: MKL's SSE2
branch, ATen without AVX, NumPy at x86-64-v2, Numba for a generic x86-64, glibc's libm
without FMA), so the stored bits are checked under two instruction sets on one machine.
Regenerate the stored digests (only for a change meant to change the agent's actions, and
say so in the commit):

    python tests/agents/test_arithmetic.py --write
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th

from npprl import inference
from npprl.agents.actor import ActorPolicy, GoalActor
from npprl.agents.pretrained import load_pretrained
from npprl.bench.arithmetic import BATCHES, ROWS, digest, fixed_inputs
from tests.tolerances import ACTION_ATOL

pytestmark = pytest.mark.arithmetic

DATA = Path(__file__).parents[1] / "data" / "actor-arithmetic.json"


def shipped_digests() -> dict[str, str]:
    policy = load_pretrained()
    obs = fixed_inputs(policy.card.observation_dim)
    out = {}
    for b in BATCHES:
        parts = [
            policy.predict({k: v[i : i + b] for k, v in obs.items()})[0] for i in range(0, ROWS, b)
        ]
        out[f"b{b}"] = digest(np.concatenate(parts))
    return out


def test_the_shipped_agent_acts_with_the_stored_bits() -> None:
    """On any machine: the digests written on another CPU (``written_on``)."""
    stored = json.loads(DATA.read_text())
    assert shipped_digests() == stored["digests"], f"stored on {stored['written_on']}"


def random_actor(hidden: list[int], seed: int, **rules: object) -> ActorPolicy:
    th.manual_seed(seed)
    actor = GoalActor(14, hidden, 5, **rules)  # type: ignore[arg-type]
    with th.no_grad():
        for p in actor.parameters():
            p.normal_(0.0, 0.5)
    return ActorPolicy(actor, {"observe_devices": True, "observe_rate_limit": True, "seed": 3})


@pytest.mark.parametrize("hidden", [[3], [64, 32, 16], [128, 128]])
def test_each_row_acts_alone(hidden: list[int]) -> None:
    """A row's action is the same alone, in any batch and in any order, bit for bit."""
    policy = random_actor(hidden, 1, command_gain=0.5, device_column=8, cooling_interlock=True)
    obs = fixed_inputs(14, 64, seed=2)
    batch = policy.predict(obs)[0]
    alone = np.stack([policy.predict({k: v[i] for k, v in obs.items()})[0] for i in range(64)])
    order = np.random.default_rng(0).permutation(64)
    shuffled = policy.predict({k: v[order] for k, v in obs.items()})[0]
    np.testing.assert_array_equal(alone, batch)
    np.testing.assert_array_equal(shuffled, batch[order])


def test_a_layer_sums_its_products_in_increasing_order_then_adds_the_bias() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(5, 23)).astype(np.float32)
    w = rng.normal(size=(11, 23)).astype(np.float32)
    b = rng.normal(size=11).astype(np.float32)
    out = inference.dense(x, *inference.layer(w, b), True)
    for i in range(5):
        for j in range(11):
            acc = np.float32(0.0)
            for k in range(23):
                acc = np.float32(acc + np.float32(x[i, k] * w[j, k]))
            acc = np.float32(acc + b[j])
            assert out[i, j] == max(acc, np.float32(0.0)), (i, j)
    np.testing.assert_allclose(
        out, np.maximum(x.astype(float) @ w.T.astype(float) + b, 0), atol=1e-5
    )


def test_tanh_and_exp_are_float64_values_rounded_once() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [rng.normal(0, 3, 60_000), rng.normal(0, 1e-3, 20_000), rng.uniform(-30, 30, 20_000),
         [0.0, -0.0, 1e-30, -1e-30, 19.0, -19.0, 0.015625, -0.015625]]
    ).astype(np.float32)[None, :]  # fmt: skip
    np.testing.assert_array_equal(
        inference.tanh(x), np.tanh(x.astype(np.float64)).astype(np.float32)
    )
    z = rng.uniform(-20.0, 2.0, (1, 50_000)).astype(np.float32)  # log-std's range
    np.testing.assert_array_equal(inference.exp(z), np.exp(z.astype(np.float64)).astype(np.float32))
    assert np.signbit(inference.tanh(np.array([[-0.0]], np.float32)))[0, 0]


def test_predict_is_the_torch_actor_to_float32_precision() -> None:
    policy = load_pretrained()
    obs = fixed_inputs(policy.card.observation_dim)
    t = [th.as_tensor(obs[k]) for k in ("observation", "achieved_goal", "desired_goal")]
    with th.no_grad():
        torch_action = policy.actor.action(*t).numpy()
    ours = policy.predict(obs)[0]
    np.testing.assert_allclose(ours, torch_action, rtol=0, atol=ACTION_ATOL)
    assert not np.array_equal(ours, torch_action)  # not torch's sums: the test would be idle


def test_sampled_actions_repeat_with_the_seed_and_differ_from_the_mean() -> None:
    obs = fixed_inputs(14, 16, seed=6)
    a = random_actor([32], 7).predict(obs, deterministic=False)[0]
    b = random_actor([32], 7).predict(obs, deterministic=False)[0]
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - random_actor([32], 7).predict(obs)[0]).max() > 1e-3
    assert a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)


def test_new_weights_are_used_at_once() -> None:
    """The layers ``predict`` reads are rebuilt when the module's weights change in place."""
    policy = random_actor([16], 8)
    obs = fixed_inputs(14, 4, seed=9)
    before = policy.predict(obs)[0]
    other = random_actor([16], 10)
    policy.actor.load_state_dict(other.actor.state_dict())
    np.testing.assert_array_equal(policy.predict(obs)[0], other.predict(obs)[0])
    assert not np.array_equal(policy.predict(obs)[0], before)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    from npprl.bench.arithmetic import machine

    doc = {"rows": ROWS, "written_on": machine(), "digests": shipped_digests()}
    DATA.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {DATA}")
