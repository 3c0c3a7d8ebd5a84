"""Slow, obvious NumPy/pure-Python reference of the §4b process, used only by the tests.

Independent of `teachermodel.feedback`: plain formulas, Python loops, and (for attribution)
brute-force enumeration of every first-in-first-out assignment of presses to actions.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

STRAY_LOG_FLOOR = -1000.0


def outcome_probabilities(attributes, rank, kappa, n_actions):
    """(P(+1), P(-1), P(0)) of one action, straight from DESIGN §4b."""
    f, _, s, b, a = (float(x) for x in attributes)
    x = rank - s + 0.5 / (n_actions - 1)
    if math.isinf(kappa):
        q = 1.0 if x > 0 else (0.0 if x < 0 else 0.5)
    else:
        q = 1.0 / (1.0 + math.exp(-kappa * x)) if kappa * x > -700 else 0.0
    k_plus, k_minus = min(1.0, 2 * b), min(1.0, 2 * (1 - b))
    p_plus = f * (a * q + (1 - a) * (1 - q)) * k_plus
    p_minus = f * (a * (1 - q) + (1 - a) * q) * k_minus
    return p_plus, p_minus, 1.0 - p_plus - p_minus


def _log(x):
    return math.log(x) if x > 0 else -math.inf


def delay_log_density(delay, mean, shape):
    if mean == 0:
        return 0.0 if delay == 0 else -math.inf
    if delay <= 0:
        return -math.inf
    mu = math.log(mean) - shape**2 / 2
    z = (math.log(delay) - mu) / shape
    return -math.log(delay) - math.log(shape) - 0.5 * math.log(2 * math.pi) - 0.5 * z * z


def delay_log_cdf(limit, mean, shape):
    """log P(delay <= limit) of the LogNormal with mean ``mean`` (0 for an infinite limit)."""
    if math.isinf(limit) or mean == 0:
        return 0.0
    z = (math.log(limit) - (math.log(mean) - shape**2 / 2)) / shape
    return math.log(0.5 * math.erfc(-z / math.sqrt(2)))


def stray_log_weight(value, stray_rate, stray_plus):
    p = stray_plus if value > 0 else 1 - stray_plus
    return max(_log(stray_rate) + _log(p), STRAY_LOG_FLOOR)


def default_span(t_start, press_time):
    times = list(t_start) + list(press_time)
    return max(times) - min(times) if times else 0.0


def _answer_log_weight(attributes, kappa, delay_shape, rank, t, tau, value, n_actions):
    p_plus, p_minus, _ = outcome_probabilities(attributes, rank, kappa, n_actions)
    p = p_plus if value > 0 else p_minus
    return _log(p) + delay_log_density(tau - t, attributes[1], delay_shape)


def log_density_latest(
    attributes,
    kappa,
    delay_shape,
    rank,
    t_start,
    press_time,
    press_value,
    n_actions,
    stray_rate,
    stray_plus=0.5,
    span=None,
):
    """One session: each press answers the latest action with t < tau."""
    if span is None:
        span = default_span(t_start, press_time)
    answered = {}
    ll = 0.0
    for tau, value in zip(press_time, press_value, strict=True):
        candidates = [i for i, t in enumerate(t_start) if t < tau]
        if not candidates or candidates[-1] in answered:
            ll += stray_log_weight(value, stray_rate, stray_plus)
        else:
            i = candidates[-1]
            answered[i] = value
            ll += _answer_log_weight(
                attributes, kappa, delay_shape, rank[i], t_start[i], tau, value, n_actions
            )
    for i, r in enumerate(rank):
        if i not in answered:
            ll += _log(outcome_probabilities(attributes, r, kappa, n_actions)[2])
    return ll - stray_rate * span


def fifo_assignments(t_start, press_time, max_delay=math.inf):
    """Every first-in-first-out assignment of one tiny session: tuples with, per press, the
    action it answers or -1 (a stray); answers are monotone, one per action, with delays in
    (0, max_delay]."""
    n, m = len(t_start), len(press_time)
    for k in range(min(n, m) + 1):
        for acts in itertools.combinations(range(n), k):
            for prs in itertools.combinations(range(m), k):
                if all(
                    0 < press_time[j] - t_start[i] <= max_delay
                    for i, j in zip(acts, prs, strict=True)
                ):
                    out = [-1] * m
                    for i, j in zip(acts, prs, strict=True):
                        out[j] = i
                    yield tuple(out)


def assignment_log_weight(
    assignment,
    attributes,
    kappa,
    delay_shape,
    rank,
    t_start,
    press_time,
    press_value,
    n_actions,
    stray_rate,
    stray_plus=0.5,
    max_delay=math.inf,
):
    """log p(presses, assignment | teacher) of one session, without the exposure term; each
    answer's delay density truncated to ``max_delay``."""
    lw = 0.0
    for j, i in enumerate(assignment):
        if i < 0:
            lw += stray_log_weight(press_value[j], stray_rate, stray_plus)
        else:
            lw += _answer_log_weight(
                attributes,
                kappa,
                delay_shape,
                rank[i],
                t_start[i],
                press_time[j],
                press_value[j],
                n_actions,
            ) - delay_log_cdf(max_delay, attributes[1], delay_shape)
    answered = set(assignment)
    return lw + sum(
        _log(outcome_probabilities(attributes, r, kappa, n_actions)[2])
        for i, r in enumerate(rank)
        if i not in answered
    )


def log_density_attribution(
    attributes,
    kappa,
    delay_shape,
    rank,
    t_start,
    press_time,
    press_value,
    n_actions,
    stray_rate,
    stray_plus=0.5,
    span=None,
    max_delay=math.inf,
):
    """One tiny session: log of the sum over every monotone partial matching whose delays
    are at most ``max_delay``, each delay's LogNormal truncated to ``max_delay``."""
    if span is None:
        span = default_span(t_start, press_time)
    terms = [
        assignment_log_weight(
            a,
            attributes,
            kappa,
            delay_shape,
            rank,
            t_start,
            press_time,
            press_value,
            n_actions,
            stray_rate,
            stray_plus,
            max_delay,
        )
        for a in fifo_assignments(t_start, press_time, max_delay)
    ]
    return float(np.logaddexp.reduce(terms)) - stray_rate * span
