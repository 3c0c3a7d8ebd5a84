"""A validated `teachermodel.study.logs.Study` as the JAX arrays the model needs.

`from_study` builds, once and in NumPy, everything the fit reads:

- `SessionActions`: what the teacher saw — per session padded actions (rank, start, duration,
  optimal, mask), the participant of each session, and the self-reports (natural scale, with
  an ``observed`` mask).  The prior predictive needs only this.
- `SessionPresses`: the observed presses per session, padded (the `attribution` likelihood
  and the posterior predictive checks read them).
- `teachermodel.feedback.LatestStatistics`: per-participant sufficient statistics of the
  `latest` likelihood, so a `latest` fit costs the same for a log ten times longer.

Sessions are the rows of every [session, ...] array, sorted by (participant, session);
participants are indexed in `Study.participants` order (sorted ids).  Padding: actions and
presses are valid prefixes of each row (``action_mask``/``press_mask``); padded press times
are ``+inf``.  All records are frozen dataclasses registered as JAX pytrees (ids and sizes
are static metadata), so they can cross ``jit``.

`section4a_statistics` is the array version of the §4a formulas of `teachermodel.study.extract`
(JAX, vmappable over posterior draws), used by the posterior predictive checks; the tests
check it against `teachermodel.study.extract.extract`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError

__all__ = [
    "SessionActions",
    "SessionPresses",
    "StudyData",
    "from_study",
    "section4a_statistics",
]

Array = Any


def _pytree(cls, meta=()):
    data = [f.name for f in dataclasses.fields(cls) if f.name not in meta]
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=list(meta))


@dataclass(frozen=True)
class SessionActions:
    """What the teachers saw, padded per session (S sessions, N actions, P participants).

    Attributes
    ----------
    rank, t_start, duration : [S, N] float
        Action rank in [0, 1], start time and duration in seconds (padding: rank 1, times 0).
    optimal, action_mask : [S, N] bool
    session_participant : [S] int
        Participant index (into ``participants``) of each session.
    report_value : [P, 5] float
        Self-reports on the natural scale in `ATTRIBUTES` order (0.5 where missing).
    report_observed : [P, 5] bool
        Which reports exist (all False when the study has none).
    participants, sessions : tuple of str (static)
        Participant ids (sorted) and the session id of each row.
    n_actions : int (static)
        ``|A|`` of the task.
    has_reports : bool (static)
        Whether the study has a self-reports table.
    """

    rank: Array
    t_start: Array
    duration: Array
    optimal: Array
    action_mask: Array
    session_participant: Array
    report_value: Array
    report_observed: Array
    participants: tuple[str, ...]
    sessions: tuple[str, ...]
    n_actions: int
    has_reports: bool

    @property
    def n_participants(self) -> int:
        """P, the number of participants."""
        return len(self.participants)


_pytree(SessionActions, meta=("participants", "sessions", "n_actions", "has_reports"))


@dataclass(frozen=True)
class SessionPresses:
    """Observed presses per session, [S, M]: time (``inf`` where padded), value (+1/−1, 0
    where padded), mask; sorted by time within each row, valid entries first."""

    time: Array
    value: Array
    mask: Array


_pytree(SessionPresses)


@dataclass(frozen=True)
class StudyData:
    """Everything the fit reads from one study (see the module docstring): ``actions``
    (`SessionActions`), ``presses`` (`SessionPresses`) and the ``latest`` statistics."""

    actions: SessionActions
    presses: SessionPresses
    latest: feedback.LatestStatistics

    def observations(self, likelihood: str, max_delay: float = math.inf):
        """The observed data the model's ``feedback`` argument takes for ``likelihood``:
        the `latest` statistics, or for ``"attribution"`` the sessions prepared for the exact
        marginal with answers up to ``max_delay`` seconds (`attribution`)."""
        if likelihood == "latest":
            return self.latest
        if likelihood == "attribution":
            return self.attribution(max_delay)
        raise ValueError(f"unknown likelihood {likelihood!r}")

    def attribution(self, max_delay: float) -> feedback.AttributionData:
        """The sessions prepared once for the `attribution` recursion
        (`teachermodel.feedback.prepare_attribution`), its band from the data."""
        sessions, masks = _feedback_arguments(self.actions, self.presses)
        return feedback.prepare_attribution(
            *sessions, **masks, max_delay=max_delay, band=self.attribution_band(max_delay)
        )

    def session_statistics(self) -> feedback.LatestStatistics:
        """The `latest` sufficient statistics per session (P = the sessions), for a
        leave-one-session-out log-likelihood."""
        sessions, masks = _feedback_arguments(self.actions, self.presses)
        return feedback.latest_statistics(
            *sessions, self.actions.n_actions, **masks, n_participants=len(self.actions.sessions)
        )

    def attribution_band(self, max_delay: float) -> int:
        """The `attribution` recursion's band for these presses
        (`teachermodel.feedback.attribution_band`)."""
        _, masks = _feedback_arguments(self.actions, self.presses)
        return feedback.attribution_band(
            self.actions.t_start, self.presses.time, **masks, max_delay=max_delay
        )


_pytree(StudyData)


def _feedback_arguments(actions: SessionActions, presses: SessionPresses):
    """The sessions as `teachermodel.feedback`'s functions take them: ``(rank, t_start,
    press_time, press_value)`` and the masks ``{action_mask, press_mask}``."""
    sessions = (actions.rank, actions.t_start, presses.time, presses.value)
    return sessions, {"action_mask": actions.action_mask, "press_mask": presses.mask}


def _pad(groups: list[np.ndarray], fill, dtype) -> np.ndarray:
    width = max([1, *(len(g) for g in groups)])
    out = np.full((len(groups), width), fill, dtype=dtype)
    for row, values in enumerate(groups):
        out[row, : len(values)] = values
    return out


def from_study(study) -> StudyData:
    """Turn a validated `teachermodel.study.logs.Study` into `StudyData`.

    Raises
    ------
    StudyError
        When the study has no actions, or ranks do not lie on the grid ``k/(|A|−1)`` of its
        action count (the `latest` statistics and the §4b threshold assume that grid).
    """
    from teachermodel import runtime

    runtime.ensure_configured()
    actions, presses = study.actions, study.presses
    if len(actions) == 0:
        raise StudyError("the study has no actions", file=study.path)
    participants = tuple(study.participants)
    index = {p: k for k, p in enumerate(participants)}
    n_actions = int(study.n_actions)
    if n_actions < 2:
        raise StudyError("the task needs at least 2 actions to rank them", file=study.path)

    level = actions["rank"].to_numpy(float) * (n_actions - 1)
    off = np.abs(level - np.round(level)) > 1e-6
    if off.any():
        rows = (np.flatnonzero(off) + 1).tolist()
        raise StudyError(
            f"rank must lie on the grid k/{n_actions - 1} of {n_actions} actions "
            "(set n_actions in study.toml if the task has more actions than the log uses)",
            file=study.path / "actions",
            column="rank",
            rows=rows,
        )

    keys = ["participant", "session"]
    action_groups = actions.groupby(keys, sort=True)
    press_rows = presses.groupby(keys, sort=True).indices
    session_keys = list(action_groups.indices)
    cols = {c: [] for c in ("rank", "t_start", "duration", "optimal", "time", "value")}
    for key in session_keys:
        rows = action_groups.indices[key]
        for c in ("rank", "t_start", "duration", "optimal"):
            cols[c].append(actions[c].to_numpy()[rows])
        prow = press_rows.get(key, np.array([], dtype=int))
        cols["time"].append(presses["t"].to_numpy(float)[prow])
        cols["value"].append(presses["value"].to_numpy(int)[prow])
    n_valid = [len(r) for r in cols["rank"]]
    action_mask = _pad([np.ones(n, bool) for n in n_valid], False, bool)
    press_mask = _pad([np.ones(len(t), bool) for t in cols["time"]], False, bool)
    session_participant = np.array([index[p] for p, _ in session_keys], dtype=np.int64)

    report_value = np.full((len(participants), len(ATTRIBUTES)), 0.5)
    report_observed = np.zeros_like(report_value, dtype=bool)
    reports = study.self_reports
    if reports is not None:
        for _, row in reports.iterrows():
            k = index[row["participant"]]
            values = row[list(ATTRIBUTES)].to_numpy(float)
            report_observed[k] = ~np.isnan(values)
            report_value[k] = np.where(report_observed[k], values, 0.5)

    session_actions = SessionActions(
        rank=jnp.asarray(_pad(cols["rank"], 1.0, float)),
        t_start=jnp.asarray(_pad(cols["t_start"], 0.0, float)),
        duration=jnp.asarray(_pad(cols["duration"], 0.0, float)),
        optimal=jnp.asarray(_pad(cols["optimal"], False, bool)),
        action_mask=jnp.asarray(action_mask),
        session_participant=jnp.asarray(session_participant),
        report_value=jnp.asarray(report_value),
        report_observed=jnp.asarray(report_observed),
        participants=participants,
        sessions=tuple(str(s) for _, s in session_keys),
        n_actions=n_actions,
        has_reports=reports is not None,
    )
    observed = SessionPresses(
        time=jnp.asarray(_pad(cols["time"], np.inf, float)),
        value=jnp.asarray(_pad(cols["value"], 0, np.int64)),
        mask=jnp.asarray(press_mask),
    )
    sessions, masks = _feedback_arguments(session_actions, observed)
    latest = feedback.latest_statistics(
        *sessions,
        n_actions,
        **masks,
        participant=session_actions.session_participant,
        n_participants=len(participants),
    )
    return StudyData(actions=session_actions, presses=observed, latest=latest)


def section4a_statistics(actions: SessionActions, press_time, press_value, press_mask) -> dict:
    """The §4a statistics per participant from padded presses [S, M] (sorted by time).

    The same formulas as `teachermodel.study.extract.extract` (net feedback in the window
    ``[t_i, t_i + d_i + 1 s]``, delay to the latest action started strictly before the
    press), in JAX so it can be vmapped over posterior draws.  Undefined values are NaN.

    Returns
    -------
    dict of str to [P] arrays
        ``frequency``, ``delay``, ``strictness``, ``bias``, ``accuracy``.
    """
    amask = actions.action_mask
    t = actions.t_start
    end = t + actions.duration + 1.0
    tau = jnp.where(press_mask, press_time, jnp.inf)
    phi = jnp.where(press_mask, press_value, 0)
    total = jnp.concatenate([jnp.zeros(tau.shape[:-1] + (1,), phi.dtype), jnp.cumsum(phi, -1)], -1)
    left = jnp.vectorize(lambda a, v: jnp.searchsorted(a, v, side="left"), signature="(m),(n)->(n)")
    right = jnp.vectorize(
        lambda a, v: jnp.searchsorted(a, v, side="right"), signature="(m),(n)->(n)"
    )
    first, last = left(tau, t), right(tau, end)
    net = jnp.sign(jnp.take_along_axis(total, last, -1) - jnp.take_along_axis(total, first, -1))
    net = jnp.where(amask, net, 0)
    t_key = jnp.where(amask, t, jnp.inf)
    latest = left(t_key, tau) - 1
    follows = press_mask & (latest >= 0)
    delay = jnp.where(follows, tau - jnp.take_along_axis(t, jnp.maximum(latest, 0), -1), 0.0)

    p, n_p = actions.session_participant, actions.n_participants

    def total_per_participant(x):
        return jax.ops.segment_sum(jnp.sum(jnp.asarray(x, float), -1), p, n_p)

    positive, negative = amask & (net == 1), amask & (net == -1)
    optimal = amask & actions.optimal
    n = total_per_participant(amask)
    n_pos, n_neg = total_per_participant(positive), total_per_participant(negative)
    correct = (optimal & positive) | (amask & ~actions.optimal & negative)
    r_pos = total_per_participant(jnp.where(positive, actions.rank, 0.0))
    r_neg = total_per_participant(jnp.where(negative, 1.0 - actions.rank, 0.0))
    n_delay = total_per_participant(follows)
    nan = jnp.nan
    strictness = 0.5 * (r_pos / jnp.maximum(n_pos, 1) + r_neg / jnp.maximum(n_neg, 1))
    return {
        "frequency": (n_pos + n_neg) / n,
        "delay": jnp.where(n_delay > 0, total_per_participant(delay) / n_delay, nan),
        "strictness": jnp.where((n_pos > 0) & (n_neg > 0), strictness, nan),
        "bias": 0.5 + 0.5 * (n_pos - total_per_participant(optimal)) / n,
        "accuracy": total_per_participant(correct) / n,
    }
