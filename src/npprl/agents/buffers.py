"""SB3's HerReplayBuffer keeping only what relabelling reads from a transition's info, and
the paper's hindsight relabelling as an option of it."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import HerReplayBuffer

from npprl.envs.mdp import HEATUP_RATE_LABEL, heat_spray_overlap

PAPER_HER_RATIO = 0.05
PAPER_HER_OFFSET = 3
PAPER_MIN_EPISODE = 5


def relabel_info(info: dict[str, Any]) -> dict[str, Any]:
    """The part of an info dict ``npprl.envs.mdp.compute_reward`` reads: the operator
    reward's device cost and a heat-up-rate violation."""
    out: dict[str, Any] = {}
    if "device_cost" in info:
        out["device_cost"] = info["device_cost"]
    if info.get("violation") == HEATUP_RATE_LABEL:
        out["violation"] = HEATUP_RATE_LABEL
    return out


RELABEL_KEYS = ("infos.device_cost", "infos.heatup_rate")
"""``relabel_info`` kept as arrays in a saved replay buffer (``checkpoints.save_buffer``):
the operator reward's device cost and the heat-up-rate violation."""


def relabel_arrays(infos: np.ndarray) -> dict[str, np.ndarray]:
    """The ``RELABEL_KEYS`` arrays of a buffer's (rows, envs) info dicts."""
    flat = infos.reshape(-1)
    cost = np.array([float(i.get("device_cost", 0.0)) for i in flat]).reshape(infos.shape)
    rate = np.array([i.get("violation") == HEATUP_RATE_LABEL for i in flat], dtype=bool)
    return dict(zip(RELABEL_KEYS, (cost, rate.reshape(infos.shape)), strict=True))


def relabel_infos(data: dict[str, np.ndarray], n: int, n_envs: int) -> np.ndarray:
    """The (n, n_envs) info dicts that ``relabel_arrays`` wrote, each what ``relabel_info``
    keeps of an info (no device cost where it was 0)."""
    cost, rate = (data[k] for k in RELABEL_KEYS)
    if cost.shape != (n, n_envs) or rate.shape != (n, n_envs):
        raise ValueError(f"infos: shape {cost.shape}, this run needs {(n, n_envs)} rows")
    out = np.empty((n, n_envs), dtype=object)
    for (r, e), c in np.ndenumerate(cost):
        info = {"device_cost": float(c)} if c else {}
        out[r, e] = relabel_info({**info, "violation": HEATUP_RATE_LABEL} if rate[r, e] else info)
    return out


def reweigh_device_costs(buffer: HerReplayBuffer, factor: float) -> None:
    """Scale the device cost each stored transition paid by ``factor``, in its reward and in
    the info that relabelling reads: a replay buffer filled under one ``device_cost_weight``,
    made as if filled under ``factor`` times it (the rest of the reward is unchanged)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    for row in range(n):
        for env, info in enumerate(buffer.infos[row]):
            cost = info.get("device_cost")
            if cost:
                buffer.rewards[row, env] -= (factor - 1.0) * cost
                info["device_cost"] = factor * cost


def add_heat_spray_costs(buffer: HerReplayBuffer, extra: float, device_column: int) -> None:
    """Charge each stored transition ``extra`` times the heat-and-spray overlap it ended
    with (``mdp.heat_spray_overlap`` of the heater and spray positions in its next
    observation, from ``device_column`` on: their setpoints, as those devices reach them
    within a decision), in its reward and in the device cost that relabelling reads: a
    buffer filled under one ``heat_spray_cost``, made as if filled under that plus ``extra``."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    positions = buffer.next_observations["observation"][:n, :, device_column : device_column + 5]
    cost = extra * heat_spray_overlap(positions.astype(np.float64))
    buffer.rewards[:n] -= cost.astype(buffer.rewards.dtype)
    for row in range(n):
        for env, info in enumerate(buffer.infos[row]):
            info["device_cost"] = float(info.get("device_cost", 0.0)) + float(cost[row, env])


class NpprlHerReplayBuffer(HerReplayBuffer):
    """SB3's buffer; with ``copy_info_dict=True`` (the operator reward) it keeps per
    transition only ``relabel_info`` of the info, so relabelled rewards carry the device cost
    and sampling deep-copies a few small dicts instead of whole infos."""

    last_sample: Any = None
    """The batch ``sample`` last returned (the smoothness terms' batch, agents.smoothness)."""

    def sample(self, batch_size: int, env: Any = None) -> Any:
        self.last_sample = super().sample(batch_size, env)
        return self.last_sample

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        pos = self.pos
        super().add(obs, next_obs, action, reward, done, infos)
        if self.copy_info_dict:
            self.infos[pos] = [relabel_info(i) for i in infos]


class PaperHerReplayBuffer(NpprlHerReplayBuffer):
    """Relabels 5% of sampled transitions with the goal achieved 3 steps later (or at the
    episode's last step if sooner), and never relabels in episodes of 5 steps or fewer: the
    relabelling the paper describes. (The authors' published code guards it with
    ``random() < 0.0``, so there it never runs.) Everything else is SB3's buffer."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.her_ratio = PAPER_HER_RATIO

    def _sample_goals(self, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        starts = self.ep_start[batch_indices, env_indices]
        lengths = self.ep_length[batch_indices, env_indices]
        offsets = (batch_indices - starts) % self.buffer_size
        target = np.minimum(offsets + PAPER_HER_OFFSET, lengths - 1)
        goal_indices = (starts + target) % self.buffer_size
        goals: np.ndarray = self.next_observations["achieved_goal"][goal_indices, env_indices]
        goals = goals.copy()
        short = lengths <= PAPER_MIN_EPISODE
        goals[short] = self.observations["desired_goal"][batch_indices[short], env_indices[short]]
        return goals
