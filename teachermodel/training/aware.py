"""The teacher-aware rule of Q-TAMER: Bayesian policy shaping with the teacher model.

A learner that reads the teacher model it believes in (Griffith et al. 2013's policy
shaping, generalised from one "consistency" number to the five attributes of the §4b
process). For every state-action pair the agent keeps a posterior over the action's rank
``r = k / (|A| - 1)``, ``k = 0 … |A| - 1`` (uniform before any feedback), and biases its
policy towards actions of high expected rank.

## The belief
:func:`belief_teacher` names the teacher model the agent believes in (``QTamerConfig.belief``):

- ``"teacher"`` (default): the run's own teacher (for a posterior teacher, the very draw that
  teaches: the agent knows its teacher);
- ``"oracle"``: the perfect teacher (F = 1, D = 0, S = 1, A = 1, κ = ∞);
- a :class:`~teachermodel.training.teacher.SimulatedTeacher`, e.g. the population mean of a
  fit (:func:`population_mean`) while the teachers are individual draws (a mis-specified
  belief).

:func:`outcome_table` turns the belief into ``P(+1 | k)``, ``P(-1 | k)``, ``P(none | k)``
by :func:`teachermodel.feedback.outcome_probabilities` (the one §4b process), each floored
at :data:`LAPSE` so that no press is impossible under the belief; the credit kernel
``c[d]`` is :func:`teachermodel.training.qtamer.credit_weights` of the belief (its delay
distribution: ``c[d] = P(lag = d)``, lag = ``floor(δ / step_seconds)``).

## Updates (the window holds the ``n = len(c)`` most recent steps of the episode)
- **A press of sign s arriving at step t** (:func:`press`): each action ``j = t - d`` of the
  window could be the one it answers. With ``P̄_j = Σ_k p_j(k) P(s | k)`` (how likely that
  action was to get this sign) and ``Z = Σ_d c[d] P̄_{t-d}``, the posterior probability that
  the press answers ``j`` is ``w_j = c[d] P̄_j / Z`` (**credit**), and the likelihood of the
  press as a function of ``j``'s rank, the other actions marginalised under their current
  beliefs, is ``c[d] P(s | k) + Z - c[d] P̄_j``. So (**meaning**, Bayes' rule)
  ``p_j(k) ∝ p_j(k) · (c[d] P(s | k) + Z - c[d] P̄_j)``: a +1 of a lenient teacher (P(+1 | k)
  flat over the upper ranks) moves little, a strict teacher's a lot; an inaccurate
  teacher's little. (Bias suppresses a sign by the same factor at every rank, so it leaves
  what one press means unchanged and acts through silence.) All ``P̄`` are computed
  before the first update; the actions are updated newest first, one row after the other;
  an action with ``c[d] = 0`` is left as it is; ``w_j`` adds to the action's *answered*
  mass ``m_j``. Several presses arriving at one step are taken one after the other, the
  +1s first.
- **Silence** (:func:`silence`): when an action leaves the window (it is ``n`` steps old) or
  its episode ends, ``p_j(k) ∝ p_j(k) · (m + (1 - m) P(none | k))``, ``m = min(1, m_j)``: the
  evidence of "no press answered it", weighted by the probability that none did (skipped
  when ``m = 1``). Under the §4b process silence is informative only through bias: a biased
  teacher's silence means "probably the suppressed sign", the more so the higher F; an
  unbiased teacher's silence (``P(none | k) = 1 - F`` at every rank) says nothing. At an
  episode's end the actions of the window go newest first, after the step's presses.
- Every update renormalises the row and sets ``H(s, a) = P(optimal) - 1/K = p(K - 1) - 1/K``
  (Griffith et al.'s quantity: the posterior probability that the action is the best one;
  0 before any feedback).

## Policy and Q
As action biasing, with a weight that fades: ε-greedy in ``Q(s, ·) + β·w(s)·H(s, ·)``, β =
``QTamerConfig.aware_beta`` (default 2), and Q learns from the env reward only. With
``QTamerConfig.aware_fade`` (default) the weight is

    ``w(s) = mean_a fresh(s, a)``,  ``fresh(s, a) = (1 - alpha) ** N(s, a)``,

``N(s, a)`` the number of Q updates of ``(s, a)`` (:func:`weight`). Under Q-learning's constant
step size, ``Q_N = (1 - alpha)^N q0 + Σ_i alpha (1 - alpha)^(N - i) target_i``: ``fresh`` is
the share of ``Q(s, a)`` that is still its initial value, and ``w(s)`` that share over the
row ``Q(s, ·)`` the policy compares. The teacher's evidence is a prior on the actions' ranks;
it weighs as much as Q's own prior still does, and Q's experience supersedes it at the rate
it supersedes ``q0``. So the teacher steers while Q knows little (β = 2: a perfect teacher's
verdicts, H = 1 - 1/K against -1/K, outweigh Q's optimistic initial values), and in every
state that is visited on and on (ε-greedy tries each action there on and on) ``w → 0``: the
policy ends greedy in Q alone, and a wrong belief or a misleading teacher can steer
exploration but cannot bias what the agent ends with. Without the fade (``aware_fade=False``,
v1) ``w = 1``: the teacher's H keeps pushing the greedy policy after Q has learned, which
left the final return of about 1 teacher in 9 just below the failure bar of
:mod:`teachermodel.training.robustness` at 2,000 episodes (docs/notes/2026-12-18-aware.md),
and β = 1 was then needed (β = 1.5 without the fade failed 16% of 256 Taxi teachers against
3% with β = 1, where the fade keeps 2% at β = 2; development runs on seed 1, 2026-12-25,
docs/notes/2026-12-25-aware.md). Measured against 1,000 teachers: ``benchmarks/RESULTS.md``,
"Teacher-aware Q-TAMER against the fitted population".

All arithmetic here is in plain Python floats, term by term in a fixed order: the JAX engine
(:mod:`teachermodel.training.engine.loop`) computes the same sums in the same order, and its
tests replay these functions bit for bit.

## Version History
- v1: initial version.
- v2: H's weight fades as Q washes out its initial values (``aware_fade``, default on);
  ``aware_beta`` 1 → 2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.training.teacher import SimulatedTeacher

__all__ = [
    "BELIEFS",
    "LAPSE",
    "belief_teacher",
    "outcome_table",
    "population_mean",
    "press",
    "silence",
    "weight",
]

BELIEFS = ("teacher", "oracle")
"""The named beliefs of the teacher-aware rule (or a `SimulatedTeacher`)."""

LAPSE = 1e-3
"""The floor of each outcome probability under the belief (a press is never impossible)."""


def belief_teacher(belief, teacher: SimulatedTeacher | None) -> SimulatedTeacher | None:
    """The teacher model the agent believes in: ``"teacher"`` → ``teacher`` itself,
    ``"oracle"`` → the perfect teacher for ``teacher``'s actions, a `SimulatedTeacher` →
    itself (``None`` teacher: no presses, no belief needed: ``None``)."""
    if teacher is None:
        return None
    if isinstance(belief, SimulatedTeacher):
        if belief.n_actions != teacher.n_actions:
            raise ValueError(
                f"a belief for {belief.n_actions} actions, the teacher has {teacher.n_actions}"
            )
        return belief
    if belief == "teacher":
        return teacher
    if belief == "oracle":
        return SimulatedTeacher.perfect(teacher.n_actions)
    raise ValueError(f"belief must be one of {BELIEFS} or a SimulatedTeacher, got {belief!r}")


def outcome_table(belief: SimulatedTeacher | None, n_actions: int) -> np.ndarray:
    """``[4, K]``: ``P(+1 | k)``, ``P(-1 | k)``, ``P(none | k)`` (each at least :data:`LAPSE`)
    of the ranks ``r_k = k / (K - 1)``, K = ``n_actions``, and ``v_k = [r_k = 1] - 1/K`` (so
    ``H = Σ_k p(k) v_k = P(optimal) - 1/K``); zeros without a belief."""
    grid = np.arange(n_actions) / (n_actions - 1)
    if belief is None:
        return np.zeros((4, n_actions))
    probs = belief.outcome_probabilities(grid)
    value = (grid == 1.0) - 1.0 / n_actions
    return np.vstack([np.maximum(np.asarray(p, dtype=float), LAPSE) for p in probs] + [value])


def population_mean(people: Sequence[SimulatedTeacher]) -> SimulatedTeacher:
    """The population's mean teacher: the mean attributes and delay shape, and the median
    κ, of ``people`` drawn from a fit (`teachermodel.training.robustness.draw_teachers`)."""
    values = np.array([[getattr(t.attributes, a) for a in ATTRIBUTES] for t in people])
    return SimulatedTeacher(
        feedback.Attributes(*(float(v) for v in values.mean(axis=0))),
        n_actions=people[0].n_actions,
        kappa=float(np.median([t.kappa for t in people])),
        delay_shape=float(np.mean([t.delay_shape for t in people])),
        name="population-mean",
    )


def _dot(row, values) -> float:
    total = 0.0
    for x, y in zip(row, values, strict=True):
        total += float(x) * float(y)
    return total


def _set_row(posterior, h, s: int, a: int, new: list[float], value) -> None:
    total = 0.0
    for x in new:
        total += x
    row = [x / total for x in new]
    posterior[s, a] = row
    h[s, a] = _dot(row, value)


def press(
    posterior: np.ndarray,
    h: np.ndarray,
    window: Sequence[list],
    credit: np.ndarray,
    table: np.ndarray,
    sign: int,
) -> None:
    """One press of ``sign`` arriving now, in place (module docstring, "A press").

    ``posterior [S, A, K]`` and ``h [S, A]``: the tables; ``window``: ``[state, action,
    answered]`` of the recent steps, newest first (``answered`` is increased); ``credit``:
    ``c[0 … n-1]``; ``table``: :func:`outcome_table`."""
    like = table[0] if sign > 0 else table[1]
    share = [float(credit[d]) * _dot(posterior[s, a], like) for d, (s, a, _) in enumerate(window)]
    z = 0.0
    for x in share:
        z += x
    if not z > 0.0:
        return
    for d, entry in enumerate(window):
        c = float(credit[d])
        if not c > 0.0:
            continue
        s, a = entry[0], entry[1]
        rest = z - share[d]
        _set_row(
            posterior,
            h,
            s,
            a,
            [float(p) * (c * float(x) + rest) for p, x in zip(posterior[s, a], like, strict=True)],
            table[3],
        )
        entry[2] += share[d] / z


def silence(posterior: np.ndarray, h: np.ndarray, entry: Sequence, table: np.ndarray) -> None:
    """The silence evidence of the step ``entry = [state, action, answered]`` leaving the
    window, in place (module docstring, "Silence")."""
    m = min(float(entry[2]), 1.0)
    if not m < 1.0:
        return
    s, a = entry[0], entry[1]
    _set_row(
        posterior,
        h,
        s,
        a,
        [
            float(p) * (m + (1.0 - m) * float(x))
            for p, x in zip(posterior[s, a], table[2], strict=True)
        ],
        table[3],
    )


def weight(beta: float, fresh: np.ndarray) -> float:
    """H's weight in the policy at one state (module docstring, "Policy and Q"):
    ``beta · mean_a fresh[a]``, ``fresh [A]`` each Q value's share of its initial value (the
    mean summed in order, as the JAX engine)."""
    total = 0.0
    for x in fresh:
        total += float(x)
    return beta * (total / len(fresh))
