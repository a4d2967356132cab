"""Agents: SAC + HER on Stable-Baselines3, presets, and the shipped pretrained actor."""

from npprl.agents.actor import ActorPolicy
from npprl.agents.presets import FAST, PAPER, PRESETS, TrainPreset
from npprl.agents.pretrained import load_pretrained

__all__ = ["FAST", "PAPER", "PRESETS", "ActorPolicy", "TrainPreset", "load_pretrained"]
