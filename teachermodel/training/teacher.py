"""Simulated teachers: the feedback process of docs/model.md §2 as a sampler, with named presets.

A :class:`SimulatedTeacher` is a frozen record of the process parameters (five attributes,
decision sharpness ``kappa``, delay shape, the task's action count). It draws feedback with
:func:`teachermodel.feedback.respond`, the one implementation of the process that the fit,
the study simulator and the training engines also run; this module adds no process logic.

Presets live in ``models/teachers/<name>.toml`` (versioned, every value commented there);
:func:`list_presets` names them and :meth:`SimulatedTeacher.from_preset` loads one.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from teachermodel import feedback, runtime, zoo
from teachermodel.errors import StudyError, from_validation

__all__ = [
    "PRESET_DIR",
    "PRESET_VERSION",
    "SimulatedTeacher",
    "TeacherPreset",
    "list_presets",
    "posterior_teachers",
]

PRESET_DIR = zoo.path("teachers")
"""Where the bundled presets live (the repository's model zoo)."""

PRESET_VERSION = 1
"""The preset file format this version reads (the ``version`` key)."""


class _PresetAttributes(BaseModel):
    """The ``[attributes]`` table of a preset file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    frequency: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    delay: float = Field(ge=0.0, allow_inf_nan=False)
    strictness: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    bias: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    accuracy: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)


class TeacherPreset(BaseModel):
    """A preset file ``models/teachers/<name>.toml`` (format version 1).

    Keys: ``version`` (1), ``description`` (one line), ``kappa`` (> 0, ``inf`` allowed),
    ``delay_shape`` (>= 0) and an ``[attributes]`` table with ``frequency``, ``delay``
    (seconds), ``strictness``, ``bias``, ``accuracy``. Unknown keys are errors.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    version: Literal[1]
    description: str = Field(min_length=1)
    kappa: float = Field(gt=0.0)
    delay_shape: float = Field(ge=0.0, allow_inf_nan=False)
    attributes: _PresetAttributes

    @field_validator("kappa")
    @classmethod
    def _kappa_not_nan(cls, value: float) -> float:
        if math.isnan(value):
            raise ValueError("kappa must be a number > 0 (inf allowed), got nan")
        return value


def list_presets(directory: str | Path | None = None) -> list[str]:
    """Names of the presets in ``directory`` (default :data:`PRESET_DIR`), sorted."""
    directory = PRESET_DIR if directory is None else Path(directory)
    return sorted(p.stem for p in directory.glob("*.toml"))


def _load_preset(path: Path) -> TeacherPreset:
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"not valid TOML: {err}", file=path) from err
    version = raw.get("version")
    if version != PRESET_VERSION:
        raise StudyError(
            f"preset format version {version!r} is not supported "
            f"(this teachermodel reads version {PRESET_VERSION})",
            file=path,
        )
    try:
        return TeacherPreset.model_validate(raw)
    except ValidationError as err:
        raise from_validation(err, "preset key", file=path) from None


@dataclass(frozen=True)
class SimulatedTeacher:
    """A simulated teacher giving binary feedback to a learning agent (docs/model.md §2).

    ## Description
    For each robot action it decides whether to respond, whether it approves (a psychometric
    threshold at ``strictness`` on the action's rank), whether it presses the sign it intended,
    whether bias suppresses that sign, and how many seconds after the action's start it
    presses. It is the generative model the fit uses as its likelihood, run forwards.

    ## Parameters
    - ``attributes``: :class:`teachermodel.feedback.Attributes` ``(frequency, delay,
      strictness, bias, accuracy)``; frequency, strictness, bias, accuracy in [0, 1], delay
      (mean seconds) >= 0. Scalars (one teacher).
    - ``n_actions``: actions per state of the task (>= 2); fixes the rank grid spacing
      ``c = 1/(n_actions - 1)`` of the approval threshold.
    - ``kappa``: decision sharpness (> 0); ``inf`` (default) is the hard rule
      "approve iff rank >= strictness" on the rank grid.
    - ``delay_shape``: σ of the log-normal delay (>= 0; 0 gives exactly ``delay`` seconds).
    - ``name``: a label (the preset name, or ``"custom"``).

    Constructors: ``SimulatedTeacher(attributes=..., n_actions=...)``,
    :meth:`from_preset` (``models/teachers/<name>.toml``; see :func:`list_presets`).

    ## Feedback semantics
    :meth:`feedback` takes the rank ``r`` of each action (docs/model.md §1: 1 optimal, 0 worst, from
    the task's optimal action values, e.g. ``teachermodel.envs.action_ranks(q_star)``) and
    returns ``(sign, delay)`` per action:

    - ``sign``: +1, -1, or 0 (no press: the teacher did not respond, or bias suppressed it);
      ``P(+1) = F [A q + (1-A)(1-q)] min(1, 2B)``,
      ``P(-1) = F [A (1-q) + (1-A) q] min(1, 2(1-B))``,
      ``q = sigmoid(kappa (r - S + c/2))``
      (see :func:`teachermodel.feedback.outcome_probabilities`);
    - ``delay``: seconds from the action's start to the press, log-normal with mean ``D``
      and shape ``delay_shape``; 0 where sign is 0, and exactly 0 when ``D = 0``.

    One press at most per action: several presses per action and presses answering no
    action are features of the study simulator, not of this teacher. How the delay maps to
    environment steps is the wrapper's business
    (:class:`teachermodel.training.wrappers.FeedbackWrapper`).

    ## Randomness
    Nothing is global. :meth:`feedback` takes a ``numpy.random.Generator`` and stays in NumPy
    (noise from :func:`teachermodel.feedback.draw_noise`, which draws 4 uniforms and one
    standard normal per action from the generator); :meth:`feedback_jax` takes a JAX PRNG key
    (jit/vmap friendly). The two paths have the same distribution, not the same streams.

    ## Version History
    - v1: initial version (attributes, presets format version 1).
    """

    attributes: feedback.Attributes
    n_actions: int
    kappa: float = math.inf
    delay_shape: float = 0.0
    name: str = "custom"

    def __post_init__(self):
        runtime.ensure_configured()  # its samplers compute in 64 bits
        attrs = feedback.Attributes(*(float(v) for v in self.attributes))
        object.__setattr__(self, "attributes", attrs)
        object.__setattr__(self, "kappa", float(self.kappa))
        object.__setattr__(self, "delay_shape", float(self.delay_shape))
        if int(self.n_actions) != self.n_actions or self.n_actions < 2:
            raise ValueError(f"n_actions must be an integer >= 2, got {self.n_actions}")
        object.__setattr__(self, "n_actions", int(self.n_actions))
        for field in ("frequency", "strictness", "bias", "accuracy"):
            value = getattr(attrs, field)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{field} must be in [0, 1], got {value}")
        if not (math.isfinite(attrs.delay) and attrs.delay >= 0.0):
            raise ValueError(f"delay must be a finite number of seconds >= 0, got {attrs.delay}")
        if not self.kappa > 0.0:
            raise ValueError(f"kappa must be > 0 (inf allowed), got {self.kappa}")
        if not (math.isfinite(self.delay_shape) and self.delay_shape >= 0.0):
            raise ValueError(f"delay_shape must be finite and >= 0, got {self.delay_shape}")

    # -- constructors ----------------------------------------------------------------------
    @classmethod
    def from_preset(
        cls, name: str, *, n_actions: int, directory: str | Path | None = None
    ) -> SimulatedTeacher:
        """The preset ``name`` (``models/teachers/<name>.toml``) for a task of ``n_actions``.

        Raises
        ------
        StudyError
            Unknown preset (the message lists the available ones), or a preset file that is
            not valid (bad TOML, unknown or misspelt key, value out of range, unsupported
            ``version``).
        """
        directory = PRESET_DIR if directory is None else Path(directory)
        path = directory / f"{name}.toml"
        available = list_presets(directory)
        if name not in available:
            raise StudyError(
                f"unknown teacher preset {name!r}; available: {', '.join(available) or 'none'}",
                file=directory,
            )
        preset = _load_preset(path)
        return cls(
            attributes=feedback.Attributes(**preset.attributes.model_dump()),
            n_actions=n_actions,
            kappa=preset.kappa,
            delay_shape=preset.delay_shape,
            name=name,
        )

    @classmethod
    def perfect(cls, n_actions: int) -> SimulatedTeacher:
        """The perfect teacher for a task of ``n_actions``: attributes
        :data:`teachermodel.feedback.PERFECT_TEACHER` (answers every action at once, +1 exactly
        for the optimal ones), ``kappa = inf``, no delay spread, named ``"perfect"`` (the
        ``perfect`` preset holds the same values)."""
        return cls(attributes=feedback.PERFECT_TEACHER, n_actions=n_actions, name="perfect")

    @classmethod
    def from_posterior(
        cls,
        path_or_tree,
        participant: str | None = None,
        *,
        seed: int | np.random.Generator,
        n_actions: int | None = None,
    ) -> SimulatedTeacher:
        """One posterior draw of a fitted participant, or a new person from the population.

        The name records where the teacher came from: ``"<participant>@<chain>.<draw>"``
        (``"new@<chain>.<draw>"`` for a new person).

        Parameters
        ----------
        path_or_tree
            A posterior file (``teachermodel fit``) or its `xarray.DataTree`.
        participant
            A fitted participant's id: their ``attributes``, ``kappa`` and ``delay_shape`` at
            one random posterior draw.  ``None``: a NEW person — the population parameters
            at one random draw, then a fresh ``z ~ N(0, I)``, ``kappa_z`` and σ_δ through the
            model itself (θ = μ + diag(τ)·L·z, the bounded κ;
            `teachermodel.analysis.summary.new_participant`).  For a ``self-report`` fit the
            population parameters are informed only by participants without reports.
        seed
            ``numpy.random.default_rng(seed)`` picks the draw (uniform over chains × draws)
            and, for a new person, seeds its ``z``; same seed ⇒ same teacher.
        n_actions
            The task's action count; default the fitted study's
            (``constant_data.n_actions``).  Another value moves the rank grid and so the
            approval threshold ``c/2`` (docs/model.md §2).

        Raises
        ------
        StudyError
            The file is not a readable posterior file, or ``participant`` is not one of its
            participants (the message lists them).
        """
        from teachermodel.model import posterior

        if isinstance(path_or_tree, (str, Path)):
            tree = posterior.load(path_or_tree)
        else:
            tree = path_or_tree
            posterior.validate(tree)
        rng = np.random.default_rng(seed)
        post = tree["posterior"]
        flat = rng.integers(int(post.sizes["chain"]) * int(post.sizes["draw"]))
        who = None if participant is None else [participant]
        return posterior_teachers(tree, [flat], rng, who, n_actions=n_actions)[0]

    def replace(self, **changes) -> SimulatedTeacher:
        """A copy with some fields or attributes changed, e.g. ``t.replace(delay=3.0, kappa=5)``.

        Attribute names (``frequency`` …) change :attr:`attributes`; other names are fields.
        The name becomes ``"custom"`` unless given.
        """
        attr_changes = {
            k: changes.pop(k) for k in list(changes) if k in feedback.Attributes._fields
        }
        changes.setdefault("name", "custom")
        return dataclasses.replace(
            self, attributes=self.attributes._replace(**attr_changes), **changes
        )

    # -- sampling --------------------------------------------------------------------------
    def outcome_probabilities(self, rank):
        """``(p_plus, p_minus, p_none)`` per action of ``rank`` (NumPy arrays)."""
        rank = np.asarray(rank, dtype=float)
        return feedback.outcome_probabilities(
            self.attributes, rank, self.kappa, self.n_actions, xp=np
        )

    def feedback(self, rank, rng: np.random.Generator):
        """The teacher's response to one action (scalar ``rank``) or a batch (array).

        Returns ``(sign, delay)``: Python ``int`` and ``float`` for a scalar rank, else NumPy
        arrays of ``rank``'s shape (int64 signs in {-1, 0, +1}, float delays in seconds).
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        rank = np.asarray(rank, dtype=float)
        noise = feedback.draw_noise(rng, rank.shape)
        sign, delay = feedback.respond(
            noise, self.attributes, rank, self.kappa, self.delay_shape, self.n_actions, xp=np
        )
        if rank.ndim == 0:
            return int(sign), float(delay)
        return np.asarray(sign, dtype=np.int64), np.asarray(delay, dtype=float)

    def feedback_jax(self, key, rank):
        """:meth:`feedback` with a JAX PRNG key: ``(sign, delay)`` JAX arrays of ``rank``'s shape.

        Traceable (``jit``, ``vmap``, ``lax.scan``); the teacher's parameters are constants.
        """
        import jax.numpy as jnp

        rank = jnp.asarray(rank, dtype=float)
        return feedback.sample_feedback(
            key, self.attributes, rank, self.kappa, self.delay_shape, self.n_actions
        )


def posterior_teachers(
    tree, flat, rng: np.random.Generator, participants=None, *, n_actions: int | None = None
) -> list[SimulatedTeacher]:
    """The teachers of posterior draws: the one home of "a teacher from a posterior draw".

    Each name records the draw: ``"<participant>@<chain>.<draw>"`` (``"new@…"`` for a new
    person). `SimulatedTeacher.from_posterior` draws one teacher with it,
    `teachermodel.training.robustness.draw_teachers` many.

    Parameters
    ----------
    tree
        A posterior file's `xarray.DataTree` (`teachermodel.model.posterior.load`).
    flat
        Flat draw indices into ``chain × draw`` (C-order), one per teacher.
    rng
        Draws a new person's ``z`` (`teachermodel.analysis.summary.new_participant`); not
        used for fitted participants.
    participants
        ``None``: new people from the population at those draws (the fit's correlations
        included).  Otherwise one fitted participant's id per draw: that person's
        ``attributes``, ``kappa`` and ``delay_shape`` at it.
    n_actions
        The task's action count (default the fitted study's).

    Raises
    ------
    StudyError
        A participant that is not one of the fit's (the message lists them).
    """
    from teachermodel.analysis import summary

    post = tree["posterior"]
    flat = np.asarray(flat, dtype=np.int64)
    chain, draw = np.divmod(flat, int(post.sizes["draw"]))
    n_actions = summary.n_actions(tree) if n_actions is None else int(n_actions)
    if participants is None:
        new = summary.new_participant(tree, rng, draws=flat)
        values, kappa, shape = new["attributes"], new["kappa"], new["delay_shape"]
        labels = ["new"] * flat.size
    else:
        ids = [str(p) for p in post["participant"].values]
        for p in participants:
            if str(p) not in ids:
                raise StudyError(f"unknown participant {p!r}; the fit has {', '.join(ids)}")
        labels = [str(p) for p in participants]
        who = np.asarray([ids.index(p) for p in labels], dtype=np.int64)
        order = ("chain", "draw", "participant")
        values = (
            post["attributes"]
            .sel(attribute=list(feedback.Attributes._fields))
            .transpose(*order, "attribute")
            .values[chain, draw, who]
        )
        kappa = post["kappa"].transpose(*order).values[chain, draw, who]
        shape = post["delay_shape"].transpose(*order).values[chain, draw, who]
    return [
        SimulatedTeacher(
            feedback.Attributes(*(float(v) for v in values[j])),
            n_actions=n_actions,
            kappa=float(kappa[j]),
            delay_shape=float(shape[j]),
            name=f"{labels[j]}@{chain[j]}.{draw[j]}",
        )
        for j in range(flat.size)
    ]
