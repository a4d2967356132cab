"""npprl: deep-reinforcement-learning operators for nuclear power plant operations."""

from npprl.registration import ENV_ID, register

__version__ = "0.7.0.dev0"

register()

__all__ = ["ENV_ID", "__version__", "register"]
