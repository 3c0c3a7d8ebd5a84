"""The §4b process: samplers, respond, and both log-densities against the slow reference."""

from __future__ import annotations

import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference_feedback as ref
from hypothesis import given, settings
from hypothesis import strategies as st

from teachermodel import feedback as fb

N_ACTIONS = 5
GRID = np.arange(N_ACTIONS) / (N_ACTIONS - 1)
# FEEDBACK_EXAMPLES=500 for a longer search
FAST = settings(max_examples=int(os.environ.get("FEEDBACK_EXAMPLES", 25)), deadline=None)

unit = st.floats(0.02, 0.98)
attributes = st.builds(fb.Attributes, unit, st.floats(0.05, 2.0), unit, unit, unit)
kappas = st.one_of(st.floats(0.1, 1e3), st.just(math.inf))
finite_kappas = st.floats(0.1, 1e3)
shapes = st.floats(0.1, 1.5)


@st.composite
def sessions(draw, max_actions, max_presses, grid=True):
    """A session: increasing action starts, presses anywhere (before the first action, several
    per action, long delays), returned unpadded as plain lists."""
    n = draw(st.integers(0, max_actions))
    m = draw(st.integers(0, max_presses))
    t0 = draw(st.floats(0.0, 5.0, allow_subnormal=False))
    gaps = draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n))
    t = list(t0 + np.cumsum([0.0, *gaps[1:]])) if n else []
    if grid:
        rank = [
            GRID[k] for k in draw(st.lists(st.integers(0, N_ACTIONS - 1), min_size=n, max_size=n))
        ]
    else:
        rank = draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n))
    lo, hi = t0 - 1.0, (t[-1] if n else t0) + 4.0
    tau = sorted(draw(st.lists(st.floats(lo, hi, allow_subnormal=False), min_size=m, max_size=m)))
    # no subnormal delays: XLA on CPU flushes them to zero
    tau = [
        min(t, key=lambda u, x=x: abs(x - u))
        if t and 0 < min(abs(x - u) for u in t) < 1e-300
        else x
        for x in tau
    ]
    if n and m and draw(st.booleans()):  # a press exactly at an action's start
        tau[draw(st.integers(0, m - 1))] = t[draw(st.integers(0, n - 1))]
        tau.sort()
    value = draw(st.lists(st.sampled_from([-1, 1]), min_size=m, max_size=m))
    return rank, t, tau, value


def pad(session, n_max, m_max):
    """Pad one session to fixed widths (garbage in the padding) + masks."""
    rank, t, tau, value = session
    n, m = len(t), len(tau)
    r = np.full(n_max, np.nan)
    r[:n] = rank
    tt = np.full(n_max, -7.0)
    tt[:n] = t
    pt = np.full(m_max, np.inf)
    pt[:m] = tau
    pv = np.zeros(m_max, dtype=int)
    pv[:m] = value
    return dict(
        rank=r,
        t_start=tt,
        press_time=pt,
        press_value=pv,
        action_mask=np.arange(n_max) < n,
        press_mask=np.arange(m_max) < m,
    )


def call(fn, attrs, kappa, sigma, padded, **kw):
    return fn(
        attrs,
        kappa,
        sigma,
        padded["rank"],
        padded["t_start"],
        padded["press_time"],
        padded["press_value"],
        N_ACTIONS,
        action_mask=padded["action_mask"],
        press_mask=padded["press_mask"],
        **kw,
    )


latest_jit = jax.jit(fb.log_density_latest, static_argnames=("n_actions",))
attribution_jit = jax.jit(fb.log_density_attribution, static_argnames=("n_actions", "band"))


def close(a, b, tol=1e-9):
    return (a == b) or abs(a - b) <= tol * max(1.0, abs(b))


# ---------------------------------------------------------------- outcome probabilities


@FAST
@given(attributes, st.floats(0.0, 1.0), kappas)
def test_outcome_probabilities_match_reference(attrs, rank, kappa):
    expected = ref.outcome_probabilities(attrs, rank, kappa, N_ACTIONS)
    for xp in (jnp, np):
        got = fb.outcome_probabilities(attrs, rank, kappa, N_ACTIONS, xp=xp)
        np.testing.assert_allclose(got, expected, atol=1e-12)
        assert abs(sum(float(p) for p in got) - 1.0) < 1e-12
    logs = fb.outcome_log_probabilities(attrs, rank, kappa, N_ACTIONS)
    np.testing.assert_allclose(np.exp(logs), expected, atol=1e-12)


def test_approval_step_at_infinite_kappa():
    q = fb.approval_probability(GRID, 0.5, math.inf, N_ACTIONS)
    np.testing.assert_array_equal(q, [0.0, 0.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(
        fb.approval_probability(GRID, 1.0, math.inf, N_ACTIONS, xp=np), [0.0, 0.0, 0.0, 0.0, 1.0]
    )


# ---------------------------------------------------------------- sampling


def test_perfect_teacher_gives_exactly_the_optimal_labels():
    rank = jnp.tile(jnp.asarray(GRID), 40)
    sign, delay = fb.sample_feedback(
        jax.random.key(0), fb.PERFECT_TEACHER, rank, math.inf, 0.5, N_ACTIONS
    )
    np.testing.assert_array_equal(sign, np.where(rank == 1.0, 1, -1))
    np.testing.assert_array_equal(delay, 0.0)
    sign_np, delay_np = fb.respond(
        fb.draw_noise(np.random.default_rng(1), rank.shape),
        fb.PERFECT_TEACHER,
        np.asarray(rank),
        math.inf,
        0.5,
        N_ACTIONS,
        xp=np,
    )
    np.testing.assert_array_equal(sign_np, np.where(rank == 1.0, 1, -1))
    np.testing.assert_array_equal(delay_np, 0.0)
    t = jnp.arange(rank.size) * 1.2
    presses = fb.sample_presses(
        jax.random.key(1), fb.PERFECT_TEACHER, math.inf, 0.5, rank, t, N_ACTIONS
    )
    assert bool(presses.mask.all())
    np.testing.assert_array_equal(presses.time, t)
    np.testing.assert_array_equal(presses.action, np.arange(rank.size))
    np.testing.assert_array_equal(presses.value, np.where(rank == 1.0, 1, -1))
    p_plus, p_minus, p_none = fb.outcome_probabilities(
        fb.PERFECT_TEACHER, GRID, math.inf, N_ACTIONS
    )
    np.testing.assert_array_equal(p_plus, GRID == 1.0)
    np.testing.assert_array_equal(p_minus, GRID < 1.0)
    np.testing.assert_array_equal(p_none, 0.0)


@FAST
@given(attributes, kappas, shapes, st.integers(0, 2**31 - 1))
def test_respond_numpy_equals_jax(attrs, kappa, sigma, seed):
    noise = fb.draw_noise(np.random.default_rng(seed), (64,))
    rank = np.resize(GRID, 64)
    sign_np, delay_np = fb.respond(noise, attrs, rank, kappa, sigma, N_ACTIONS, xp=np)
    noise_j = fb.Noise(*map(jnp.asarray, noise))
    sign_j, delay_j = jax.jit(fb.respond, static_argnames=("n_actions",))(
        noise_j, attrs, rank, kappa, sigma, n_actions=N_ACTIONS
    )
    assert isinstance(sign_np, np.ndarray)
    np.testing.assert_array_equal(sign_np, sign_j)
    np.testing.assert_allclose(delay_np, delay_j, rtol=1e-12)


def test_sampler_frequencies_match_outcome_probabilities():
    attrs = fb.Attributes(0.7, 0.45, 0.55, 0.38, 0.85)
    kappa, sigma, n = 6.0, 0.4, 40_000
    rank = jnp.repeat(jnp.asarray(GRID), n)
    sign, delay = jax.jit(fb.sample_feedback, static_argnames="n_actions")(
        jax.random.key(7), attrs, rank, kappa, sigma, n_actions=N_ACTIONS
    )
    sign = np.asarray(sign).reshape(N_ACTIONS, n)
    expected = np.stack(fb.outcome_probabilities(attrs, GRID, kappa, N_ACTIONS, xp=np), -1)
    observed = np.stack([(sign == 1).sum(1), (sign == -1).sum(1), (sign == 0).sum(1)], -1)
    chi2 = ((observed - n * expected) ** 2 / (n * expected)).sum()
    assert chi2 < 33.4  # 99.9% quantile of chi-square with 10 degrees of freedom
    d = np.asarray(delay).reshape(N_ACTIONS, n)[sign != 0]
    sd = attrs.delay * math.sqrt(math.expm1(sigma**2))
    assert abs(d.mean() - attrs.delay) < 5 * sd / math.sqrt(d.size)
    assert np.all(np.asarray(delay).reshape(N_ACTIONS, n)[sign == 0] == 0.0)


def test_sample_presses_batch_strays_and_order():
    attrs = fb.Attributes(0.6, 0.5, 0.5, 0.5, 0.9)
    n_sessions, n = 300, 40
    rank = jnp.resize(jnp.asarray(GRID), (n_sessions, n))
    t = jnp.arange(n) * 1.2 + jnp.zeros((n_sessions, 1))
    mask = jnp.arange(n) < jnp.arange(n_sessions)[:, None] % n + 1
    presses = fb.sample_presses(
        jax.random.key(3),
        attrs,
        5.0,
        0.3,
        rank,
        t,
        N_ACTIONS,
        stray_rate=0.05,
        mask=mask,
        duration=1.2,
    )
    time, value, valid, action = map(np.asarray, presses)
    assert time.shape[0] == n_sessions and time.shape[1] > n
    # valid first, sorted by time, padding marked
    assert np.all(np.diff(valid.astype(int), axis=1) <= 0)
    assert np.all(np.diff(np.where(valid, time, 1e300), axis=1) >= 0)
    assert np.all(value[valid] != 0) and np.all(value[~valid] == 0)
    assert np.all(np.isinf(time[~valid]))
    # answers come only from valid actions, after their start
    answer = valid & (action >= 0)
    rows = np.nonzero(answer)[0]
    assert np.all(np.asarray(mask)[rows, action[answer]])
    assert np.all(time[answer] >= np.asarray(t)[rows, action[answer]])
    # stray counts: Poisson(rate * span), inside the span
    stray = valid & (action < 0)
    span = (np.asarray(mask).sum(1) - 1) * 1.2 + 1.2
    expected = 0.05 * span.sum()
    assert abs(stray.sum() - expected) < 5 * math.sqrt(expected)
    assert np.all((time[stray] >= 0.0) & (time[stray] <= np.repeat(span, stray.sum(1))))
    with pytest.raises(ValueError, match="max_strays"):
        jax.jit(lambda k, rate: fb.sample_presses(k, attrs, 5.0, 0.3, rank, t, N_ACTIONS, rate))(
            jax.random.key(0), 0.05
        )


# ---------------------------------------------------------------- log-densities vs reference


@FAST
@given(attributes, finite_kappas, shapes, sessions(8, 10, grid=False), st.sampled_from([1e-3, 0.3]))
def test_latest_matches_reference(attrs, kappa, sigma, session, stray_rate):
    rank, t, tau, value = session
    expected = ref.log_density_latest(
        attrs, kappa, sigma, rank, t, tau, value, N_ACTIONS, stray_rate
    )
    got = float(call(latest_jit, attrs, kappa, sigma, pad(session, 8, 10), stray_rate=stray_rate))
    assert close(got, expected), (got, expected)


@FAST
@given(attributes, finite_kappas, shapes, sessions(5, 4, grid=False), st.sampled_from([1e-3, 0.5]))
def test_attribution_matches_brute_force(attrs, kappa, sigma, session, stray_rate):
    rank, t, tau, value = session
    expected = ref.log_density_attribution(
        attrs, kappa, sigma, rank, t, tau, value, N_ACTIONS, stray_rate
    )
    padded = pad(session, 5, 4)
    got = float(call(attribution_jit, attrs, kappa, sigma, padded, stray_rate=stray_rate, band=5))
    assert close(got, expected), (got, expected)
    latest = float(call(latest_jit, attrs, kappa, sigma, padded, stray_rate=stray_rate))
    assert got >= latest - 1e-9 * max(1.0, abs(latest))


@FAST
@given(
    attributes, finite_kappas, shapes, sessions(6, 5, grid=False), st.sampled_from([0.7, 1.5, 3.0])
)
def test_banded_attribution_matches_brute_force_with_a_maximum_delay(
    attrs, kappa, sigma, session, max_delay
):
    # a band narrower than the session: only actions up to max_delay before a press count
    rank, t, tau, value = session
    expected = ref.log_density_attribution(
        attrs, kappa, sigma, rank, t, tau, value, N_ACTIONS, 0.05, max_delay=max_delay
    )
    padded = pad(session, 6, 5)
    band = fb.attribution_band(
        padded["t_start"],
        padded["press_time"],
        action_mask=padded["action_mask"],
        press_mask=padded["press_mask"],
        max_delay=max_delay,
    )
    got = float(
        call(
            attribution_jit,
            attrs,
            kappa,
            sigma,
            padded,
            stray_rate=0.05,
            max_delay=max_delay,
            band=band,
        )
    )
    assert close(got, expected), (got, expected)
    assert close(
        got,
        float(
            call(
                fb.log_density_attribution,
                attrs,
                kappa,
                sigma,
                padded,
                stray_rate=0.05,
                max_delay=max_delay,
            )
        ),
    )


def test_attribution_under_jit_needs_a_band():
    padded = pad(([0.5], [0.0], [0.3], [1]), 2, 2)
    with pytest.raises(ValueError, match="band"):
        jax.jit(
            lambda t: call(
                fb.log_density_attribution,
                fb.Attributes(0.5, 0.5, 0.5, 0.5, 0.5),
                3.0,
                0.5,
                {**padded, "t_start": t},
            )
        )(padded["t_start"])


@settings(max_examples=10, deadline=None)
@given(
    attributes, finite_kappas, shapes, st.lists(sessions(6, 8), min_size=1, max_size=5), st.data()
)
def test_latest_statistics_equal_per_press(attrs, kappa, sigma, batch, data):
    participant = np.array(
        data.draw(st.lists(st.integers(0, 2), min_size=len(batch), max_size=len(batch)))
    )
    participant = np.concatenate([participant, np.zeros(5 - len(batch), dtype=int)])
    padded = [pad(s, 6, 8) for s in batch + [([], [], [], [])] * (5 - len(batch))]
    stacked = {k: np.stack([p[k] for p in padded]) for k in padded[0]}
    per_session = np.asarray(call(latest_jit, attrs, kappa, sigma, stacked))
    stats = fb.latest_statistics(
        stacked["rank"],
        stacked["t_start"],
        stacked["press_time"],
        stacked["press_value"],
        N_ACTIONS,
        action_mask=stacked["action_mask"],
        press_mask=stacked["press_mask"],
        participant=participant,
        n_participants=3,
    )
    assert stats.counts.shape == (3, N_ACTIONS, 3)
    np.testing.assert_array_equal(
        stats.counts.sum((1, 2)),
        np.bincount(participant, stacked["action_mask"].sum(1), minlength=3),
    )
    got = fb.log_density_latest_from_statistics(stats, attrs, kappa, sigma, N_ACTIONS)
    expected = np.bincount(participant, per_session, minlength=3)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


def test_latest_statistics_reject_ranks_off_the_grid():
    with pytest.raises(ValueError, match="grid"):
        fb.latest_statistics([[0.3, 1.0]], [[0.0, 1.0]], [[0.5]], [[1]], N_ACTIONS)


def test_padding_and_batch_shape():
    rng = np.random.default_rng(0)
    attrs = fb.Attributes(0.7, 0.4, 0.5, 0.6, 0.8)
    padded = [
        pad(
            (
                list(rng.choice(GRID, n)),
                list(np.arange(n) * 1.1),
                sorted(rng.uniform(-1, n, m)),
                list(rng.choice([-1, 1], m)),
            ),
            7,
            9,
        )
        for n, m in [(3, 2), (7, 9), (0, 3), (4, 0)]
    ]
    stacked = {k: np.stack([p[k] for p in padded]) for k in padded[0]}
    for fn in (fb.log_density_latest, fb.log_density_attribution):
        batch = call(fn, attrs, 4.0, 0.5, stacked)
        assert batch.shape == (4,)
        for i, p in enumerate(padded[1:2], start=1):  # the full row
            n, m = p["action_mask"].sum(), p["press_mask"].sum()
            alone = fn(
                attrs,
                4.0,
                0.5,
                p["rank"][:n],
                p["t_start"][:n],
                p["press_time"][:m],
                p["press_value"][:m],
                N_ACTIONS,
            )
            assert close(float(batch[i]), float(alone))


# ---------------------------------------------------------------- latest vs attribution


def test_attribution_equals_latest_when_the_assignment_is_forced():
    t = np.arange(4) * 1.2
    tau = t + np.array([0.1, 0.5, 1.2, 3.0])  # one press in each (t_i, t_i+1]
    session = (list(GRID[[4, 0, 1, 3]]), list(t), list(tau), [1, -1, -1, 1])
    attrs = fb.Attributes(0.8, 0.4, 0.6, 0.5, 0.9)
    padded = pad(session, 5, 4)
    a = float(call(attribution_jit, attrs, 3.0, 0.6, padded, stray_rate=0.0, band=5))
    b = float(call(latest_jit, attrs, 3.0, 0.6, padded, stray_rate=0.0))
    assert math.isfinite(a) and close(a, b, 1e-12)
    assert float(call(attribution_jit, attrs, 3.0, 0.6, padded, band=5)) > b  # strays add paths


def test_attribution_close_to_latest_for_short_delays():
    # delays 0.25 s (shape 0.2) against 1.2 s spacing: tail answers rarely look like strays
    attrs = fb.Attributes(0.7, 0.25, 0.6, 0.45, 0.85)
    kappa, sigma, n_sessions, n = 8.0, 0.2, 20, 40
    rank = jnp.resize(jnp.asarray(GRID), (n_sessions, n))
    t = jnp.arange(n) * 1.2 + jnp.zeros((n_sessions, 1))
    p = fb.sample_presses(jax.random.key(5), attrs, kappa, sigma, rank, t, N_ACTIONS)
    args = (attrs, kappa, sigma, rank, t, p.time, p.value, N_ACTIONS)
    for stray_rate, typical, worst in [(1e-6, 1e-4, 1e-3), (fb.DEFAULT_STRAY_RATE, 0.01, 0.5)]:
        latest = fb.log_density_latest(*args, press_mask=p.mask, stray_rate=stray_rate)
        attribution = fb.log_density_attribution(*args, press_mask=p.mask, stray_rate=stray_rate)
        gap = np.asarray(attribution - latest)
        # with the default rate, a 4-sigma delay is about as likely to be a stray
        assert np.all(gap >= -1e-9) and np.median(gap) < typical and gap.max() < worst, gap


# ---------------------------------------------------------------- gradients


@pytest.mark.parametrize("fn", [fb.log_density_latest, fb.log_density_attribution])
def test_gradients_are_finite(fn):
    rng = np.random.default_rng(2)
    t = list(np.arange(6) * 1.2)
    sessions = [
        (list(rng.choice(GRID, 6)), t, sorted(rng.uniform(-1, 9, m)), list(rng.choice([-1, 1], m)))
        for m in (0, 3, 8)
    ]
    # tied timestamps and tiny delays
    sessions.append(
        (list(GRID[[4, 0, 3, 4, 1, 2]]), t, [0.0, 1.2 + 1e-7, 2.4, 3.6 + 1e-7], [1, -1, 1, 1])
    )
    padded = [pad(s, 6, 8) for s in sessions]
    data = {k: jnp.asarray(np.stack([p[k] for p in padded])) for k in padded[0]}

    def loss(params):
        attrs, kappa, sigma = params
        return call(fn, attrs, kappa, sigma, data).sum()

    grad = jax.jit(jax.value_and_grad(loss))
    for attrs in (
        fb.Attributes(0.7, 0.4, 0.5, 0.6, 0.8),
        fb.Attributes(0.5, 1.0, 0.5, 0.5, 0.5),
        fb.Attributes(0.999, 0.01, 0.01, 0.001, 0.999),
        fb.Attributes(0.9, 1e-6, 0.5, 0.5, 0.9),
    ):
        params = (fb.Attributes(*map(jnp.asarray, attrs)), jnp.asarray(1e3), jnp.asarray(0.4))
        value, g = grad(params)
        leaves = jax.tree.leaves(g)
        assert math.isfinite(float(value)) and all(bool(jnp.isfinite(x)) for x in leaves), leaves
    stats = fb.latest_statistics(
        data["rank"],
        data["t_start"],
        data["press_time"],
        data["press_value"],
        N_ACTIONS,
        action_mask=data["action_mask"],
        press_mask=data["press_mask"],
    )
    g = jax.grad(
        lambda a: fb.log_density_latest_from_statistics(stats, a, 5.0, 0.4, N_ACTIONS).sum()
    )(fb.Attributes(*map(jnp.asarray, (0.7, 0.4, 0.5, 0.5, 0.8))))
    assert all(bool(jnp.isfinite(x)) for x in g)


def test_attribution_finds_long_delays_that_latest_misses():
    # mean delay 2 s against actions 1.3 s apart: most presses land after the next start
    attrs = fb.Attributes(0.9, 2.0, 0.6, 0.5, 0.85)
    kappa, sigma, n_sessions, n = 8.0, 0.3, 10, 40
    rank = jnp.resize(jnp.asarray(GRID), (n_sessions, n))
    t = jnp.arange(n) * 1.3 + jnp.zeros((n_sessions, 1))
    p = fb.sample_presses(jax.random.key(3), attrs, kappa, sigma, rank, t, N_ACTIONS)
    grid = np.linspace(0.5, 3.5, 31)

    def best(fn, **kw):
        ll = [
            float(
                jnp.sum(
                    fn(
                        attrs._replace(delay=d),
                        kappa,
                        sigma,
                        rank,
                        t,
                        p.time,
                        p.value,
                        N_ACTIONS,
                        press_mask=p.mask,
                        **kw,
                    )
                )
            )
            for d in grid
        ]
        return grid[int(np.argmax(ll))]

    band = fb.attribution_band(t, p.time, press_mask=p.mask, max_delay=8.0)
    got = best(fb.log_density_attribution, max_delay=8.0, band=band)
    assert abs(got - 2.0) <= 0.2
    assert best(fb.log_density_latest) < 1.2  # latest pins presses to the next action


# ---------------------------------------------------------------- per-sign rates (teacher_v2)

logits = st.floats(-6.0, 8.0)


@FAST
@given(attributes, logits, logits, finite_kappas, shapes, sessions(6, 6, grid=False))
def test_rates_replace_frequency_and_bias_exactly(attrs, l_plus, l_minus, kappa, sigma, session):
    """With ``rates`` = (logit ρ₊, logit ρ₋) both likelihoods equal the slow reference at the
    teacher (F, B) = `frequency_bias`(ρ₊, ρ₋): the same §4b family, in smooth coordinates."""
    rho = 1 / (1 + np.exp(-np.array([l_plus, l_minus])))
    f, b = (float(x) for x in fb.frequency_bias(*rho, xp=np))
    np.testing.assert_allclose(fb.sign_rates(f, b, xp=np), rho, rtol=1e-12)
    teacher = attrs._replace(frequency=f, bias=b)
    rank, t, tau, value = session
    padded = pad(session, 6, 6)
    rates = (l_plus, l_minus)
    expected = ref.log_density_latest(teacher, kappa, sigma, rank, t, tau, value, N_ACTIONS, 0.01)
    got = float(call(latest_jit, attrs, kappa, sigma, padded, stray_rate=0.01, rates=rates))
    assert close(got, expected, 1e-8), (got, expected)
    expected = ref.log_density_attribution(
        teacher, kappa, sigma, rank, t, tau, value, N_ACTIONS, 0.01, max_delay=3.0
    )
    got = float(
        call(
            fb.log_density_attribution,
            attrs,
            kappa,
            sigma,
            padded,
            stray_rate=0.01,
            max_delay=3.0,
            rates=rates,
        )
    )
    assert close(got, expected, 1e-8), (got, expected)


def test_rates_gradient_is_smooth_across_unbiased():
    """In (F, B) the likelihood has a corner at B = ½; in (η, Δ) its gradient is continuous
    there: the one-sided slopes in Δ agree at Δ = 0 for a person who answers every action."""
    counts = jnp.zeros((1, N_ACTIONS, 3)).at[0, :, 0].set(30.0).at[0, 0, 1].set(20.0)
    stats = fb.LatestStatistics(
        counts,
        jnp.array([0.0]),
        jnp.array([0.0]),
        jnp.array([0.0]),
        jnp.array([0.0]),
        jnp.array([0.0]),
        jnp.array([0.0]),
    )
    attrs = fb.Attributes(0.9, 0.5, 0.5, 0.5, 0.9)

    def ll(delta, eta=4.0):
        return fb.log_density_latest_from_statistics(
            stats, attrs, 10.0, 0.5, N_ACTIONS, rates=(eta + delta / 2, eta - delta / 2)
        )[0]

    slope = jax.grad(ll)
    np.testing.assert_allclose(slope(1e-6), slope(-1e-6), rtol=1e-4)

    def ll_fb(bias):  # the same teacher in (F, B): the slopes either side of ½ differ
        return fb.log_density_latest_from_statistics(
            stats, attrs._replace(frequency=0.98, bias=bias), 10.0, 0.5, N_ACTIONS
        )[0]

    left, right = jax.grad(ll_fb)(0.5 - 1e-6), jax.grad(ll_fb)(0.5 + 1e-6)
    assert abs(left - right) > 1.0
