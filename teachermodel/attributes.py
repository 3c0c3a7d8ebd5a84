"""The five teacher attributes: their names and order, the perfect teacher, their link scales.

The one home of this vocabulary; it imports nothing heavy, so the schemas and the CLI's
input checks use it without starting JAX.
"""

from __future__ import annotations

from typing import Any, NamedTuple

__all__ = [
    "ATTRIBUTES",
    "Attributes",
    "IS_LOGIT",
    "LINKS",
    "LOGIT",
    "PERFECT_TEACHER",
]


class Attributes(NamedTuple):
    """The five teacher attributes (a JAX pytree); each field broadcasts like an array.

    frequency: probability of responding to an action, in [0, 1].
    delay: mean delay in seconds, >= 0 (0: presses at the action's start exactly).
    strictness: approval threshold on the rank scale, in [0, 1].
    bias: in [0, 1]; 0.5 is unbiased, below 0.5 suppresses +1, above 0.5 suppresses -1.
    accuracy: probability of emitting the intended sign, in [0, 1].
    """

    frequency: Any
    delay: Any
    strictness: Any
    bias: Any
    accuracy: Any


ATTRIBUTES: tuple[str, ...] = Attributes._fields
"""The attribute order of every column, of θ and of the ``attribute`` coordinate."""

PERFECT_TEACHER = Attributes(frequency=1.0, delay=0.0, strictness=1.0, bias=0.5, accuracy=1.0)
"""The perfect teacher (use with ``kappa = inf``): +1 at once for rank-1 actions, -1 otherwise."""

LINKS = {
    "frequency": "logit",
    "delay": "log",
    "strictness": "logit",
    "bias": "logit",
    "accuracy": "logit",
}
"""The link scale of each attribute: self-reports are compared with the fit on this scale,
and the simulated population draws each attribute on it."""

IS_LOGIT = tuple(LINKS[a] == "logit" for a in ATTRIBUTES)
"""Per attribute, in `ATTRIBUTES` order: whether its link is the logit (else the log)."""

LOGIT = frozenset(a for a in ATTRIBUTES if LINKS[a] == "logit")
"""The attributes on the unit interval (logit link)."""
