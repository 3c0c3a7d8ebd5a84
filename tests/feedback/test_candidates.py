"""The actions each press can answer (`teachermodel.feedback.candidates`), against brute force:
the band is the most actions any valid press can answer, and `prepare_attribution` lets press
j answer exactly the valid actions that started before it, at most ``max_delay`` earlier,
with their delays."""

from __future__ import annotations

import numpy as np
import pytest

from teachermodel import feedback as fb


def _sessions(seed: int, b=3, n=7, m=6):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 10.0, (b, n)), -1)
    tau = np.sort(rng.uniform(-0.5, 11.0, (b, m)), -1)
    amask = np.arange(n) < rng.integers(1, n + 1, (b, 1))
    pmask = np.arange(m) < rng.integers(0, m + 1, (b, 1))
    return t, tau, amask, pmask


def _answerable(t, tau, amask, pmask, max_delay):
    """[B, M, N]: press j may answer action i."""
    delta = tau[:, :, None] - t[:, None, :]
    return pmask[:, :, None] & amask[:, None, :] & (delta > 0) & (delta <= max_delay)


@pytest.mark.parametrize("max_delay", [np.inf, 2.5, 0.8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_candidates_are_the_actions_a_press_can_answer(seed, max_delay):
    t, tau, amask, pmask = _sessions(seed)
    ok = _answerable(t, tau, amask, pmask, max_delay)
    band = fb.attribution_band(t, tau, action_mask=amask, press_mask=pmask, max_delay=max_delay)
    assert band == max(1, ok.sum(-1).max())
    data = fb.prepare_attribution(
        np.ones_like(t),
        t,
        tau,
        np.ones_like(tau),
        action_mask=amask,
        press_mask=pmask,
        max_delay=max_delay,
        band=band + 1,  # a band wider than needed changes nothing but the padding
    )
    candidate, allowed = np.asarray(data.candidate), np.asarray(data.allowed)
    log_delay = np.asarray(data.log_delay)
    for s, j in np.ndindex(ok.shape[:2]):
        answers = sorted(candidate[s, j][allowed[s, j]])
        assert answers == list(np.flatnonzero(ok[s, j])), (s, j)
        delays = tau[s, j] - t[s, candidate[s, j][allowed[s, j]]]
        np.testing.assert_allclose(np.exp(log_delay[s, j][allowed[s, j]]), delays)
    assert data.band == band + 1
