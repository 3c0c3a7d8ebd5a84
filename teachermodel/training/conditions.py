"""Teacher conditions of sweeps: who teaches each run.

A :class:`Condition` names one teacher of a sweep: a fixed
:class:`~teachermodel.training.teacher.SimulatedTeacher`, a :class:`PosteriorTeacher` (a teacher
from a posterior file, drawn anew for every run from the run's seed), or none. :func:`teacher` reads
the command line's ``--teacher`` word; :func:`figure3` and :func:`attribute_sweep` build the grids
that :mod:`teachermodel.training.sweep` trains.  A *baseline* condition varies no attribute:
the teacher the others modify (``"perfect"``, the perfect teacher
`SimulatedTeacher.perfect`, or ``"base"``) and no teacher (``"none"``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.training.teacher import SimulatedTeacher

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "FIGURE3_DELAY_SHAPE",
    "FIGURE3_VALUES",
    "Condition",
    "PosteriorTeacher",
    "attribute_sweep",
    "figure3",
    "parse_settings",
    "parse_values",
    "teacher",
]

FIGURE3_VALUES = {
    "frequency": (0.1, 0.3, 0.5, 0.7, 0.9),
    "delay": (0.6, 1.2, 1.8, 2.4, 3.0),  # seconds: 0.5 to 2.5 steps of 1.2 s
    "strictness": (0.0, 0.2, 0.4, 0.6, 0.8),
    "bias": (0.0, 0.25, 0.75, 0.9, 1.0),
    "accuracy": (0.5, 0.6, 0.7, 0.8, 0.9),
}
"""The values of Figure 3's grid: each attribute varied alone from the perfect teacher."""

FIGURE3_DELAY_SHAPE = 0.3
"""The log-normal spread of the delayed teachers of Figure 3 (a human-like spread of
reaction times, as the ``slow`` preset; the perfect teacher's delay 0 has none)."""


@dataclass(frozen=True, eq=False)
class PosteriorTeacher:
    """A teacher from a posterior file, drawn anew for each run.

    The construction draws one teacher, so an unknown participant or a bad change raises
    here (`StudyError`, `ValueError`, `TypeError`) rather than in the middle of a sweep.

    Parameters
    ----------
    tree
        The posterior file's `xarray.DataTree` (`teachermodel.model.posterior.load`).
    participant
        A fitted participant's id: each run gets one posterior draw of that person.
        ``None``: each run gets a new person from the population.
    n_actions
        The task's action count.
    changes
        ``(name, value)`` pairs applied to every draw (`SimulatedTeacher.replace`).
    draw_seed
        Mixed with each run's seed to pick its draw; another value gives other draws.
    """

    tree: xr.DataTree
    participant: str | None
    n_actions: int
    changes: tuple[tuple[str, float], ...] = ()
    draw_seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "changes", tuple(self.changes))
        self.draw(0)

    @property
    def name(self) -> str:
        """The participant's id, or ``"new"`` for new people from the population."""
        return "new" if self.participant is None else str(self.participant)

    def draw(self, seed: int) -> SimulatedTeacher:
        """The teacher of the run with ``seed``: same seed, same teacher.

        `SimulatedTeacher.from_posterior` with ``numpy.random.default_rng([draw_seed,
        seed])``; its name records the draw (``"P03@1.27"``, ``"new@0.4"``; ``*`` marks
        changes).
        """
        rng = np.random.default_rng([self.draw_seed, int(seed)])
        drawn = SimulatedTeacher.from_posterior(
            self.tree, self.participant, seed=rng, n_actions=self.n_actions
        )
        if not self.changes:
            return drawn
        return drawn.replace(name=f"{drawn.name}*", **dict(self.changes))

    def replace(self, **changes) -> PosteriorTeacher:
        """The same source with more ``changes`` (later values win)."""
        merged = dict(self.changes) | changes
        return PosteriorTeacher(
            self.tree, self.participant, self.n_actions, tuple(merged.items()), self.draw_seed
        )

    def describe(self) -> dict:
        """A JSON description (without the draws)."""
        return {
            "participant": self.participant,
            "changes": dict(self.changes),
            "draw_seed": self.draw_seed,
            "n_actions": self.n_actions,
        }


@dataclass(frozen=True)
class Condition:
    """One teacher of a sweep.

    Parameters
    ----------
    name
        Unique in the sweep.
    teacher
        A fixed teacher, a :class:`PosteriorTeacher` (one draw per run), or ``None``
        (no teacher).
    attribute, value
        The attribute varied and its value (``None`` for a baseline condition).
    """

    name: str
    teacher: SimulatedTeacher | PosteriorTeacher | None
    attribute: str | None = None
    value: float | None = None

    def teacher_for(self, seed: int) -> SimulatedTeacher | None:
        """The teacher of this condition's run with ``seed``."""
        if isinstance(self.teacher, PosteriorTeacher):
            return self.teacher.draw(seed)
        return self.teacher


def teacher(
    spec: str, n_actions: int, changes: dict[str, float] | None = None, *, draw_seed: int = 0
) -> SimulatedTeacher | PosteriorTeacher | None:
    """The teacher of the command line's ``--teacher`` word, with ``changes`` applied.

    Parameters
    ----------
    spec
        ``"none"`` (no teacher), a preset name (``models/teachers``), or a posterior file:
        ``FILE.nc:PARTICIPANT`` (that fitted participant) or ``FILE.nc`` (new people from the
        population), a :class:`PosteriorTeacher` drawn anew for each run.
    n_actions
        The task's action count.
    changes
        Attribute or field changes (``{"delay": 2.0}``).
    draw_seed
        A posterior teacher's :attr:`PosteriorTeacher.draw_seed`.

    Raises
    ------
    StudyError
        Unknown preset or participant, an unreadable file, or a bad change.
    """
    if spec == "none":
        if changes:
            raise StudyError("--set needs a teacher; 'none' has no attributes")
        return None
    path, sep, participant = spec.rpartition(":")
    if not (sep and path.endswith(".nc")):
        path, participant = spec, ""
    try:
        if path.endswith(".nc"):
            from teachermodel.model import posterior

            return PosteriorTeacher(
                posterior.load(path),
                participant or None,
                n_actions,
                tuple((changes or {}).items()),
                draw_seed,
            )
        base = SimulatedTeacher.from_preset(spec, n_actions=n_actions)
        return base.replace(name=f"{base.name}*", **changes) if changes else base
    except StudyError:
        raise  # already names its file and column
    except (TypeError, ValueError) as err:
        raise StudyError(f"bad teacher setting: {err}") from err


def parse_values(text: str | None) -> list[float]:
    """``"0.1,0.5,0.9"`` → ``[0.1, 0.5, 0.9]`` (the CLI's ``--values``)."""
    try:
        values = [float(v) for v in (text or "").split(",") if v.strip()]
    except ValueError:
        raise StudyError(f"--values expects numbers separated by commas, got {text!r}") from None
    if not values:
        raise StudyError("--values needs at least one number")
    return values


def parse_settings(items: Sequence[str]) -> dict[str, float]:
    """``["delay=2", "kappa=5"]`` → ``{"delay": 2.0, "kappa": 5.0}`` (the CLI's ``--set``)."""
    settings = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            settings[name.strip()] = float(value)
        except ValueError:
            raise StudyError(f"--set expects NAME=NUMBER, got {item!r}") from None
    return settings


def figure3(n_actions: int, values: dict[str, Sequence[float]] | None = None) -> list[Condition]:
    """The paper's Figure-3 conditions: the perfect teacher, no teacher, and each attribute of
    ``values`` (default :data:`FIGURE3_VALUES`) varied alone from the perfect teacher."""
    values = FIGURE3_VALUES if values is None else values
    perfect = SimulatedTeacher.perfect(n_actions)
    conditions = [Condition("perfect", perfect), Condition("none", None)]
    for attribute, vals in values.items():
        extra = {"delay_shape": FIGURE3_DELAY_SHAPE} if attribute == "delay" else {}
        conditions += [
            Condition(
                f"{attribute}={v:g}",
                perfect.replace(**{attribute: v}, **extra),
                attribute,
                float(v),
            )
            for v in vals
        ]
    return conditions


def attribute_sweep(
    base: SimulatedTeacher | PosteriorTeacher | None, attribute: str, values: Sequence[float]
) -> list[Condition]:
    """``base`` (as the baseline condition ``"perfect"`` when it has the perfect teacher's
    attributes, else ``"base"``), no teacher, and ``attribute`` of ``base`` set to each of
    ``values``."""
    if base is None:
        raise StudyError("an attribute sweep needs a teacher to vary, not 'none'")
    if attribute not in ATTRIBUTES:
        raise StudyError(f"unknown attribute {attribute!r}; one of {', '.join(ATTRIBUTES)}")
    perfect = isinstance(base, SimulatedTeacher) and tuple(base.attributes) == tuple(
        feedback.PERFECT_TEACHER
    )
    conditions = [Condition("perfect" if perfect else "base", base), Condition("none", None)]
    try:
        conditions += [
            Condition(f"{attribute}={v:g}", base.replace(**{attribute: v}), attribute, float(v))
            for v in values
        ]
    except ValueError as err:
        raise StudyError(f"bad value of {attribute}: {err}") from err
    return conditions
