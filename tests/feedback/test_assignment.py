"""The assignment as a latent variable: exact draws (against brute-force enumeration), its
statistics' likelihood (against the slow reference), reproducibility."""

from __future__ import annotations

import collections

import jax
import numpy as np
import pytest
import reference_feedback as ref
from scipy import stats

from teachermodel import feedback as fb

N_ACTIONS = 5
N, M = 4, 4
ATTRS = fb.Attributes(0.7, 1.1, 0.6, 0.45, 0.85)
KAPPA, SIGMA, STRAY, MAX_DELAY = 4.0, 0.6, 0.05, 3.0
# tiny sessions: delays that reach the next actions, several presses per action, a press
# before the first action, a session without presses, a band (3) narrower than the session
SESSIONS = [
    ([1.0, 0.5, 0.25, 0.75], [0.0, 1.2, 2.4, 3.6], [0.9, 1.5, 2.0, 4.5], [1, -1, 1, 1]),
    ([0.0, 1.0, 0.5], [0.0, 0.7, 1.9], [-0.2, 1.0, 1.1, 2.5], [1, 1, -1, -1]),
    ([0.25, 0.5], [0.0, 1.0], [], []),
    ([0.75, 0.5, 1.0, 0.0], [0.0, 1.2, 2.4, 3.6], [2.0, 2.1, 2.2], [-1, 1, 1]),
    ([0.5, 0.5, 1.0], [0.0, 0.4, 0.8], [0.5, 0.9, 1.3, 1.7], [1, 1, 1, -1]),
]


def _padded():
    rows = []
    for rank, t, tau, value in SESSIONS:
        n, m = len(t), len(tau)
        r, tt, pt, pv = np.ones(N), np.zeros(N), np.full(M, np.inf), np.zeros(M, int)
        r[:n], tt[:n], pt[:m], pv[:m] = rank, t, tau, value
        rows.append((r, tt, pt, pv, np.arange(N) < n, np.arange(M) < m))
    return [np.array(c) for c in zip(*rows, strict=True)]


@pytest.fixture(scope="module")
def filtered():
    rank, t, tau, value, amask, pmask = _padded()
    band = fb.attribution_band(t, tau, action_mask=amask, press_mask=pmask, max_delay=MAX_DELAY)
    assert band < N  # the aggregate state is exercised
    data = fb.prepare_attribution(
        rank, t, tau, value, action_mask=amask, press_mask=pmask, max_delay=MAX_DELAY, band=band
    )
    weights = fb.attribution_weights(data, ATTRS, KAPPA, SIGMA, N_ACTIONS, stray_rate=STRAY)
    return data, weights, fb.forward_filter(data, weights, STRAY, keep_states=True)


def _enumerated(session):
    rank, t, tau, value = session
    found = list(ref.fifo_assignments(t, tau, MAX_DELAY))
    lw = np.array(
        [
            ref.assignment_log_weight(
                a, ATTRS, KAPPA, SIGMA, rank, t, tau, value, N_ACTIONS, STRAY, max_delay=MAX_DELAY
            )
            for a in found
        ]
    )
    return found, lw


def test_forward_filter_is_the_exact_marginal(filtered):
    _, _, recursion = filtered
    for b, (rank, t, tau, value) in enumerate(SESSIONS):
        expected = ref.log_density_attribution(
            ATTRS, KAPPA, SIGMA, rank, t, tau, value, N_ACTIONS, STRAY, max_delay=MAX_DELAY
        )
        assert np.isclose(float(recursion.log_likelihood[b]), expected, rtol=1e-12)


def test_sampled_assignments_match_brute_force_enumeration(filtered):
    data, weights, recursion = filtered
    draws = 20_000
    sample = jax.jit(jax.vmap(lambda k: fb.sample_assignment(k, data, weights, recursion)))
    drawn = sample(jax.random.split(jax.random.key(3), draws))
    answered, action = np.asarray(drawn.answered), np.asarray(drawn.action)
    for b, session in enumerate(SESSIONS):
        m = len(session[2])
        seen = collections.Counter(
            tuple(int(action[d, b, j]) if answered[d, b, j] else -1 for j in range(m))
            for d in range(draws)
        )
        found, lw = _enumerated(session)
        assert set(seen) <= set(found)  # only FIFO assignments within max_delay
        p = np.exp(lw - np.logaddexp.reduce(lw))
        freq = np.array([seen.get(a, 0) for a in found]) / draws
        assert 0.5 * np.abs(p - freq).sum() < 0.02, (b, p, freq)
        if len(found) > 1:
            keep = p * draws >= 5  # chi-square on the cells with enough expected draws
            observed = np.append(freq[keep] * draws, freq[~keep].sum() * draws)
            expected = np.append(p[keep] * draws, p[~keep].sum() * draws)
            nonzero = expected > 0
            assert stats.chisquare(observed[nonzero], expected[nonzero]).pvalue > 1e-4


def test_statistics_of_an_assignment_give_its_log_weight(filtered):
    data, _, _ = filtered
    participant = np.arange(len(SESSIONS))
    candidate = np.asarray(data.candidate)
    for b, session in enumerate(SESSIONS):
        found, lw = _enumerated(session)
        for a, expected in zip(found, lw, strict=True):
            answered = np.zeros((len(SESSIONS), M), bool)
            k = np.zeros((len(SESSIONS), M), int)
            for j, i in enumerate(a):
                if i >= 0:
                    answered[b, j] = True
                    k[b, j] = int(np.flatnonzero(candidate[b, j] == i)[-1])
            action = np.take_along_axis(candidate, k[..., None], -1)[..., 0]
            stats_ = fb.assignment_statistics(
                data, fb.Assignment(answered, action, k), N_ACTIONS, participant, len(SESSIONS)
            )
            got = fb.log_density_latest_from_statistics(
                stats_, ATTRS, KAPPA, SIGMA, N_ACTIONS, stray_rate=STRAY, max_delay=MAX_DELAY
            )[b]
            span = ref.default_span(session[1], session[2])
            assert np.isclose(float(got), expected - STRAY * span, rtol=1e-10), (b, a)


def test_draws_are_reproducible_from_the_key(filtered):
    data, weights, recursion = filtered
    one = fb.sample_assignment(jax.random.key(7), data, weights, recursion)
    two = fb.sample_assignment(jax.random.key(7), data, weights, recursion)
    other = [
        fb.sample_assignment(jax.random.key(s), data, weights, recursion).action
        for s in range(8, 16)
    ]
    assert all(np.array_equal(x, y) for x, y in zip(one, two, strict=True))
    assert any(not np.array_equal(one.action, o) for o in other)
