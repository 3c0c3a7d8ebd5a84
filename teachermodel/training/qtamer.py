"""Q-TAMER: tabular Q-learning plus a TAMER model of the teacher's feedback.

- :class:`QTamer` with :class:`QTamerConfig`: Q-learning plus a TAMER model of the teacher's
  feedback (Knox & Stone's TAMER+RL), the agent of the paper's §4.3; :func:`credit_weights`
  is its credit-assignment kernel. The teacher-aware rule ``"aware"`` (Bayesian policy
  shaping with the teacher model the agent believes in) is specified in
  :mod:`teachermodel.training.aware`.

NumPy only. The reference loop of :class:`QTamer` over ``env.step`` is
:func:`teachermodel.training.reference.train`; the vectorised JAX engine with the same semantics is
:mod:`teachermodel.training.engine`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from teachermodel.envs.qlearning import QLearner
from teachermodel.training import aware
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import STEP_SECONDS

__all__ = [
    "CREDITS",
    "DELAY_COVERAGE",
    "MAX_LAG",
    "RULES",
    "QTamer",
    "QTamerConfig",
    "credit_weights",
]


RULES = ("shaping", "biasing", "sharing", "aware")
"""Q-TAMER's combination rules of Q and H: Knox & Stone's TAMER+RL three, and the
teacher-aware ``"aware"`` (:mod:`teachermodel.training.aware`)."""

CREDITS = ("window", "delay")
"""Q-TAMER's credit-assignment kernels (see :func:`credit_weights`)."""


@dataclass(frozen=True)
class QTamerConfig:
    """The hyper-parameters of :class:`QTamer` (both engines read the same record).

    - ``rule``: how H enters, one of :data:`RULES` (default ``"shaping"``):
      ``"shaping"``: Q learns from ``r + beta * H(s, a)``;
      ``"biasing"``: the policy maximises ``Q(s, .) + beta * H(s, .)``, Q learns from ``r``;
      ``"sharing"``: with probability ``share`` the policy follows ``argmax H(s, .)``;
      ``"aware"``: H is the posterior probability that the action is optimal (less 1/|A|)
      from the teacher model the agent believes in (:mod:`teachermodel.training.aware`),
      the policy maximises ``Q(s, .) + aware_beta * w(s) * H(s, .)``, Q learns from ``r``.
    - ``beta``: weight of H in shaping and biasing (default 10: a verdict outweighs the
      step cost of 1, so the teacher's ±1 dominates what Q learns early).
    - ``aware_beta``: weight of H under ``"aware"`` (default 2: a perfect teacher's
      verdicts outweigh Q's initial values; H is a probability).
    - ``aware_fade``: under ``"aware"``, whether H's weight fades as Q washes out its
      initial values (default ``True``): ``w(s)`` is the mean over the actions of
      ``(1 - alpha) ** (Q updates of (s, a))``, the share of ``Q(s, ·)`` that is still
      ``q0``; ``False``: ``w = 1`` (:mod:`teachermodel.training.aware`, "Policy and Q").
    - ``share``: control-sharing probability ``p`` (default 0.5; only for ``"sharing"``).
    - ``alpha``, ``gamma``, ``epsilon``, ``q0``: Q-learning's step size (0.1), discount
      (0.99), exploration rate (0.1, constant) and initial value (0).
    - ``h_alpha``: step size of H towards a feedback value (default 1: an entry credited
      with all of a press takes its value, H is the teacher's latest verdict).
    - ``credit``: the credit-assignment kernel (:func:`credit_weights`), ``"delay"``
      (default: TAMER's credit by the teacher's delay distribution) or ``"window"``
      (uniform over the arrival step and the ``window`` steps before it, default 1).
    - ``belief``: the teacher model of ``"aware"`` (:func:`aware.belief_teacher`):
      ``"teacher"`` (default: the run's teacher), ``"oracle"`` (the perfect teacher,
      `SimulatedTeacher.perfect`), or a `SimulatedTeacher`
      (e.g. :func:`aware.population_mean`); its delay distribution is the credit kernel.
      Not used by the other rules.

    The defaults reproduce the paper's §4.3 findings best among the rules and settings we
    measured (``benchmarks/RESULTS.md``, "Figure 3"; docs/notes/2026-12-12-figure3.md).
    """

    rule: Literal["shaping", "biasing", "sharing", "aware"] = "shaping"
    beta: float = 10.0
    share: float = 0.5
    alpha: float = 0.1
    gamma: float = 0.99
    epsilon: float = 0.1
    q0: float = 0.0
    h_alpha: float = 1.0
    credit: Literal["window", "delay"] = "delay"
    window: int = 1
    belief: str | SimulatedTeacher = "teacher"
    aware_beta: float = 2.0
    aware_fade: bool = True

    def __post_init__(self):
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {RULES}, got {self.rule!r}")
        if not isinstance(self.aware_fade, bool):
            raise ValueError(f"aware_fade must be True or False, got {self.aware_fade!r}")
        if self.credit not in CREDITS:
            raise ValueError(f"credit must be one of {CREDITS}, got {self.credit!r}")
        for name in ("alpha", "gamma", "epsilon", "share", "h_alpha"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if not all(math.isfinite(v) for v in (self.beta, self.q0, self.aware_beta)):
            raise ValueError("beta, aware_beta and q0 must be finite")
        if int(self.window) != self.window or self.window < 0:
            raise ValueError(f"window must be an integer >= 0, got {self.window}")
        if not (isinstance(self.belief, SimulatedTeacher) or self.belief in aware.BELIEFS):
            raise ValueError(
                f"belief must be one of {aware.BELIEFS} or a SimulatedTeacher, got {self.belief!r}"
            )

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """``(shaping beta, biasing beta, sharing p)``: the active rule's, 0 for the others
        (``"aware"`` biases the policy by ``aware_beta``)."""
        biasing = {"biasing": self.beta, "aware": self.aware_beta}.get(self.rule, 0.0)
        return (
            self.beta if self.rule == "shaping" else 0.0,
            biasing,
            self.share if self.rule == "sharing" else 0.0,
        )

    def believed(self, teacher: SimulatedTeacher | None) -> SimulatedTeacher | None:
        """Whose delay distribution gives the credit kernel: under ``"aware"`` the
        belief (:func:`aware.belief_teacher`), under the other rules ``teacher``."""
        if self.rule == "aware":
            return aware.belief_teacher(self.belief, teacher)
        return teacher


DELAY_COVERAGE = 0.999
"""The share of the teacher's delay distribution a ``"delay"`` kernel spans."""

MAX_LAG = 256
"""The longest ``"delay"`` kernel, in steps."""


def _lag_cdf(delay: float, shape: float, step_seconds: float, lags: np.ndarray) -> np.ndarray:
    """``P(floor(delta / step_seconds) <= d)`` for the lags ``d``, δ the teacher's delay."""
    edges = step_seconds * (lags + 1.0)
    if delay == 0.0:
        return np.ones(lags.size)
    if shape == 0.0:
        return (edges > delay).astype(float)  # a point mass at ``delay``
    mu = math.log(delay) - 0.5 * shape**2
    scale = shape * math.sqrt(2.0)
    return np.array([0.5 * (1.0 + math.erf((math.log(x) - mu) / scale)) for x in edges])


def credit_weights(
    config: QTamerConfig,
    teacher: SimulatedTeacher | None = None,
    step_seconds: float = STEP_SECONDS,
) -> np.ndarray:
    """The credit kernel ``c[d]``, d = 0..w: the share of a press arriving at step ``t``
    that goes to the action of step ``t - d``. Sums to 1.

    - ``"delay"`` (TAMER's credit assignment with the teacher's delay density):
      ``c[d] = P(floor(δ / step_seconds) = d)``, δ log-normal with mean
      ``teacher.attributes.delay`` and shape ``teacher.delay_shape`` (the wrapper's
      delay→steps rule), over the lags ``0..w`` that hold :data:`DELAY_COVERAGE` of it,
      renormalised. A teacher without delay (or no teacher) gives ``c = [1]``. ``window``
      is not used.
    - ``"window"``: the teacher's delay unknown, uniform ``c[d] = 1 / (w + 1)`` over
      ``w = config.window`` steps before the arrival step.

    Under the rule ``"aware"`` the kernel is that of the teacher the agent believes in
    (:meth:`QTamerConfig.believed`), not of ``teacher`` itself.
    """
    teacher = config.believed(teacher)
    if config.credit == "window":
        n = int(config.window) + 1
        return np.full(n, 1.0 / n)
    if teacher is None:
        return np.ones(1)
    delay, shape = float(teacher.attributes.delay), float(teacher.delay_shape)
    cdf = _lag_cdf(delay, shape, step_seconds, np.arange(MAX_LAG, dtype=float))
    if cdf[-1] < DELAY_COVERAGE:
        raise ValueError(
            f"the teacher's delays (mean {delay} s) reach beyond {MAX_LAG} "
            f"steps of {step_seconds} s"
        )
    n = int(np.argmax(cdf >= DELAY_COVERAGE)) + 1
    p = np.diff(np.r_[0.0, cdf[:n]])
    return p / p.sum()


class QTamer(QLearner):
    """Q-TAMER: tabular Q-learning on the env reward plus a TAMER model ``H(s, a)`` of the
    teacher's feedback (Knox & Stone 2010/2012, TAMER+RL), the agent of paper §4.3.

    ## Parameters
    - ``n_states``, ``n_actions``: table sizes; ``rng``: the agent's generator.
    - ``config``: a :class:`QTamerConfig` (rule, beta, share, alpha, gamma, epsilon, q0,
      h_alpha, credit, window, belief, aware_beta, aware_fade).
    - ``credit``: the kernel ``c[0..w]`` (default :func:`credit_weights` ``(config)``, which
      for ``credit="delay"`` knows no teacher and gives ``[1]``: pass
      ``credit_weights(config, teacher)``).
    - ``table``: under ``"aware"``, the believed outcome probabilities
      (:func:`aware.outcome_table` ``(config.believed(teacher), n_actions)``; required).

    ## Combination rules (``config.rule``; β = ``beta``, p = ``share``)
    - **reward shaping** (default): Q learns from ``r + β·H(s, a)``, the policy is
      ε-greedy in Q. Only this rule lets the teacher change what Q converges to: a lenient
      teacher's +1 for a poor action (Taxi: bumping into a wall, rank 0.8) pays β − 1 per
      step of a loop, and a b = 1 teacher, who never says −1, pays β − 2 for each step away
      and back, more than delivering the passenger — so both stop the agent from learning the
      task, as the paper's §4.3 found, while biasing and sharing recover (measured in
      ``benchmarks/RESULTS.md``).
    - **action biasing**: Q learns from ``r``; the policy is ε-greedy in ``Q + β·H``.
    - **control sharing**: Q learns from ``r``; the non-exploring policy follows
      ``argmax H(s, ·)`` with probability p, ``argmax Q(s, ·)`` otherwise.
    - **teacher-aware** (``"aware"``): Q learns from ``r``; the policy is ε-greedy in
      ``Q + aware_beta·w(s)·H``, ``w(s)`` the mean of ``(1 - alpha) ** N(s, a)`` over the
      actions (``N``: the entry's Q updates so far; ``w = 1`` without ``aware_fade``), where
      H is the posterior probability that the action is optimal
      (less 1/|A|) under a posterior over each action's rank, updated by Bayes' rule with
      the believed teacher's outcome probabilities and delay distribution
      (:mod:`teachermodel.training.aware`; its feedback semantics replace the
      mean-of-arrivals update below).

    ## Feedback semantics
    The agent sees the presses delivered at step ``t`` (``info["feedback"]`` of
    :class:`teachermodel.training.wrappers.FeedbackWrapper`: a press made δ s after its action
    arrives ``floor(δ / step_seconds)`` steps later; presses pending at the episode's end
    arrive with its final step). It does not know which action a press answers (nor uses
    the event's ``step``): presses arriving at step ``t`` — their net value ``f̄``, the mean
    of their signs — credit the actions of steps ``t - w … t`` of the current episode with
    the kernel ``c``: for d = 0, 1, …, w in this order (skipping steps before the episode's
    start), ``H(s_{t-d}, a_{t-d}) += h_alpha · c[d] · (f̄ − H(s_{t-d}, a_{t-d}))``.
    H starts at 0. Then Q is updated for step ``t`` (shaping uses the updated H):
    ``Q(s,a) += alpha·(r + β_shaping·H(s,a) + γ·max Q(s',·) − Q(s,a))``, no bootstrap on
    termination (truncation bootstraps).

    ## Randomness
    :meth:`act` draws exactly four uniforms per step from ``rng`` — explore ``u_e``,
    random action ``u_a``, tie ``u_t``, sharing ``u_s`` — whatever it decides: explore iff
    ``u_e < ε`` (action ``floor(u_a·|A|)``); else follow H iff ``u_s < p``; ties among the
    maxima are broken by taking the ``floor(u_t·n_ties)``-th of them. The JAX engine makes the
    same decisions from the same four numbers (its tests replay this agent bit for bit).

    ## Version History
    - v1: initial version (three rules, delay and window kernels, mean-of-arrivals update).
    - v2: the teacher-aware rule ``"aware"`` and :meth:`end_episode`.
    - v3: under ``"aware"`` H's weight fades with Q's updates (``aware_fade``), β 1 → 2.
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        rng: np.random.Generator,
        config: QTamerConfig | None = None,
        credit: Sequence[float] | None = None,
        table: np.ndarray | None = None,
    ):
        config = QTamerConfig() if config is None else config
        super().__init__(
            n_states, n_actions, rng, alpha=config.alpha, gamma=config.gamma, q0=config.q0
        )
        self.config = config
        self.h = np.zeros((n_states, n_actions))
        credit = credit_weights(config) if credit is None else np.asarray(credit, dtype=float)
        if credit.ndim != 1 or credit.size < 1:
            raise ValueError("credit must be a 1-d kernel c[0..w]")
        self.credit = credit
        self._step_size = config.h_alpha * credit  # h_alpha * c[d], as the JAX engine
        self._shaping, self._biasing, self._sharing = config.coefficients
        self._recent: deque = deque(maxlen=credit.size)  # newest first
        self.table = None
        if config.rule == "aware":
            if table is None or np.shape(table) != (4, n_actions):
                raise ValueError("the aware rule needs its outcome table [4, n_actions]")
            self.table = np.asarray(table, dtype=float)
            self.posterior = np.full((n_states, n_actions, n_actions), 1.0 / n_actions)
            self.fresh = np.ones((n_states, n_actions))  # Q's share of its initial value
            self._fade = 1.0 - config.alpha if config.aware_fade else 1.0

    def action_values(self, state: int) -> np.ndarray:
        """Q(s, ·), plus the biasing weight times H(s, ·) under action biasing and
        ``"aware"`` (there the weight fades, :func:`aware.weight`)."""
        if self.table is None:
            return self.q[state] + self._biasing * self.h[state]
        return self.q[state] + aware.weight(self._biasing, self.fresh[state]) * self.h[state]

    def act(self, state: int, epsilon: float = 0.0) -> int:
        """An ε-greedy action (ties broken at random; control sharing may follow H)."""
        n_actions = self.q.shape[1]
        u_explore, u_action, u_tie, u_share = self.rng.random(4)
        if u_explore < epsilon:
            return int(u_action * n_actions)
        values = self.h[state] if u_share < self._sharing else self.action_values(state)
        best = np.flatnonzero(values == values.max())
        return int(best[int(u_tie * best.size)])

    def begin_episode(self) -> None:
        """Forget the steps of the previous episode (feedback never credits across episodes)."""
        self._recent.clear()

    def end_episode(self) -> None:
        """The episode ended (after its last :meth:`observe`): under ``"aware"`` the steps
        still in the window get their silence evidence, newest first."""
        if self.table is not None:
            for entry in self._recent:
                aware.silence(self.posterior, self.h, entry, self.table)

    def learn_feedback(self, values: Sequence[int]) -> None:
        """Credit the presses arriving now (signs ``values``) to the recent steps."""
        if len(values) == 0:
            return
        if self.table is not None:  # one press after the other, the +1s first
            for sign in sorted((int(v) for v in values), reverse=True):
                aware.press(self.posterior, self.h, self._recent, self.credit, self.table, sign)
            return
        net = float(sum(int(v) for v in values)) / len(values)
        for (state, action, _), step in zip(self._recent, self._step_size, strict=False):
            h = self.h[state, action]
            self.h[state, action] = h + step * (net - h)

    def observe(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminated: bool,
        feedback: Sequence[int] = (),
    ) -> float:
        """One step: credit the presses delivered with it, then the Q update; the TD error."""
        if self.table is not None and len(self._recent) == self._recent.maxlen:
            aware.silence(self.posterior, self.h, self._recent[-1], self.table)  # leaves
        self._recent.appendleft([state, action, 0.0])  # the step, and its answered mass
        self.learn_feedback(feedback)
        shaped = reward + self._shaping * self.h[state, action]
        if self.table is not None:
            self.fresh[state, action] *= self._fade
        return self.update(state, action, shaped, next_state, terminated)
