"""Explanations of an agent's decisions: what moved each device (``attribute``), what the
agent expects from each objective (``values.ValueSplit``), and what holding a device would
have done (``counterfactual``). Works for any saved actor; ``attribute`` needs Captum (the
``explain`` extra)."""

from npprl.explain.attribution import Attribution, attribute, baseline, input_names
from npprl.explain.counterfactual import Counterfactual, counterfactual
from npprl.explain.values import ValueSplit

__all__ = [
    "Attribution",
    "Counterfactual",
    "ValueSplit",
    "attribute",
    "baseline",
    "counterfactual",
    "input_names",
]
