"""Run an exported actor without PyTorch: onnxruntime and NumPy only.

    from npprl.deploy import load_onnx_pretrained
    agent = load_onnx_pretrained()            # the shipped agent's actor.onnx
    env = agent.make_env()                    # the environment it was trained for
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)

``npprl export`` writes such files (``npprl.agents.onnx_export``); this module imports
neither torch nor Stable-Baselines3. Needs ``onnxruntime`` (the ``onnx`` extra).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from npprl.agent import INPUTS, Agent, AgentCard

CARD_KEY = "npprl.card"
SQUASHED = "squashed"
"""The graph output the agent runs: tanh(mean), before the card's rules (which
``npprl.agent.Agent.act`` applies; the ``action`` output has them built in, for a runtime
without npprl)."""
PRETRAINED_DIR = Path(__file__).parent / "agents" / "pretrained"


class OnnxNetwork:
    """The network of an exported file, run by onnxruntime (its ``squashed`` output)."""

    def __init__(self, session: Any) -> None:
        self.session = session

    def squashed(
        self,
        observation: NDArray[np.float32],
        achieved: NDArray[np.float32],
        desired: NDArray[np.float32],
        noise: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        if noise is not None:
            raise ValueError("an exported actor holds the deterministic action only")
        arrays = dict(zip(INPUTS, (observation, achieved, desired), strict=True))
        (out,) = self.session.run([SQUASHED], arrays)
        return np.asarray(out, dtype=np.float32)


class OnnxPolicy(Agent):
    """The agent of an exported file: ``npprl.agent.Agent`` over onnxruntime's network, with
    the card the file carries (deterministic only: the file holds the mean action)."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise ImportError(
                'running an ONNX actor needs onnxruntime: pip install -e ".[onnx]"'
            ) from None
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such file")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(
                str(self.path), options, providers=["CPUExecutionProvider"]
            )
            meta = self.session.get_modelmeta().custom_metadata_map
            card = AgentCard.from_dict(json.loads(meta[CARD_KEY]))
        except Exception as exc:  # not ONNX, truncated, or not written by npprl export
            first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else ""
            raise ValueError(
                f"{self.path}: not an actor written by npprl export ({type(exc).__name__}: {first})"
            ) from None
        outputs = [o.name for o in self.session.get_outputs()]
        if SQUASHED not in outputs:
            raise ValueError(
                f"{self.path}: written by npprl export before 0.8 (outputs {outputs}, no "
                f"{SQUASHED!r}): export it again with npprl export"
            )
        super().__init__(card, OnnxNetwork(self.session))
        self.observation_dim = card.observation_dim


def load_onnx(path: str | Path) -> OnnxPolicy:
    """An exported actor (a file of ``npprl export``)."""
    return OnnxPolicy(path)


def load_onnx_pretrained(name: str = "fast") -> OnnxPolicy:
    """The shipped agent's ONNX file (``npprl/agents/pretrained/NAME/actor.onnx``)."""
    path = PRETRAINED_DIR / name / "actor.onnx"
    if not path.exists():
        raise FileNotFoundError(f"no ONNX file for the pretrained agent {name!r} ({path})")
    return OnnxPolicy(path)
