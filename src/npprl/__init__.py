"""npprl: deep-reinforcement-learning operators for nuclear power plant operations."""

__version__ = "0.1.0"
