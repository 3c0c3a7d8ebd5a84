"""The per-run JAX loop of :mod:`teachermodel.training.engine`: one Q-TAMER run as a scan.

``group`` trains a group of runs one after another (``lax.map``); each run is a
``lax.while_loop`` over chunks of steps, each chunk a ``lax.scan`` of ``make_step`` over
bulk-drawn, agent-independent noise (``draw``). The semantics are those of
:class:`teachermodel.training.qtamer.QTamer` in :func:`teachermodel.training.reference.train`; the
engine's docstring says how they are kept identical.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import lax

from teachermodel import feedback
from teachermodel.training.engine import believe, philox

__all__ = [
    "Params",
    "draw",
    "drawn_signs",
    "first_above",
    "group",
    "initial_carry",
    "initial_uniform",
    "make_step",
    "prepare",
    "responded_signs",
]


class Params(NamedTuple):
    """Per-run parameters (a pytree of arrays with a leading run axis under ``lax.map``)."""

    attributes: feedback.Attributes
    kappa: object
    delay_shape: object
    shaping: object
    biasing: object
    sharing: object
    alpha: object
    gamma: object
    epsilon: object
    q0: object
    step_size: object  # [W] h_alpha * c[d] (the aware rule: c[d] of its belief)
    zero: object  # int 0, unknown to the compiler (see `rounded`)
    outcome: object  # [4, |A|] the aware rule's `aware.outcome_table` (zeros otherwise)
    n_credit: object  # int, the aware rule's kernel length n (its window)


def first_above(cum, u):
    """``numpy.argmax(cum > u)``: first index whose cumulative probability exceeds ``u``
    (0 when none does, as ``categorical_sample``)."""
    i = jnp.searchsorted(cum, u, side="right")
    return jnp.where(i >= cum.shape[0], 0, i)


def rounded(x, zero):
    """``x`` as it is, but rounded before it enters a sum: XLA:CPU fuses ``a * b + c`` into
    one fused multiply-add (one rounding instead of two), NumPy does not; XOR-ing the bits
    with a run-time zero hides the product from the fusion, so the engine computes exactly
    what the reference loop computes."""
    return lax.bitcast_convert_type(lax.bitcast_convert_type(x, jnp.int64) ^ zero, x.dtype)


def maximum(values):
    """The largest of a list of scalars, as elementwise ops (XLA fuses them with their
    neighbours; a reduction would be an operation of its own in the step)."""
    m = values[0]
    for v in values[1:]:
        m = jnp.maximum(m, v)
    return m


def tie_pick(values, u):
    """The ``floor(u * n)``-th of the ``n`` maxima of the scalars ``values`` (as
    ``QTamer.act``), unrolled over the actions like :func:`maximum`."""
    top = maximum(values)
    best = [(v == top).astype(jnp.int64) for v in values]
    k = jnp.floor(u * sum(best)).astype(jnp.int64)
    count, pick = 0, jnp.int64(len(values) - 1)
    for j in range(len(values) - 1):  # the first j whose running count of maxima exceeds k
        count = count + best[j]
        pick = jnp.where((count > k) & (pick == len(values) - 1), j, pick)
    return pick


def draw(key, n, start):
    """The agent-independent noise of steps ``start … start + n - 1`` (``n`` even) of the run
    of ``key`` (``uint32 [2]``), in bulk: per step two Philox blocks (counter ``(step, block,
    0, 0)``), eight uniforms. Returns ``u [7, n]`` (explore, random action, tie, sharing: the
    agent's; the env outcome and the reset; the teacher's answer) and ``z [n]``, standard
    normals by Box-Muller from the eighth uniforms of steps ``2m`` and ``2m + 1``."""
    step = jnp.asarray(start, dtype=jnp.uint32) + jnp.arange(n, dtype=jnp.uint32)
    blocks = jnp.arange(2, dtype=jnp.uint32)[:, None]
    # the barrier keeps the four words of a block one computation (else each user redoes it)
    words = lax.optimization_barrier(philox.philox4x32((step, blocks, 0, 0), key))
    u = philox.to_unit(jnp.concatenate(words))
    radius = jnp.sqrt(-2.0 * jnp.log1p(-u[7, 0::2]))
    angle = (2.0 * jnp.pi) * u[7, 1::2]
    z = jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle)], axis=1).reshape(n)
    return u[:7], z


def initial_uniform(key):
    """The uniform of a run's first reset (counter ``(0, 0, 1, 0)``, apart from the steps)."""
    return philox.to_unit(philox.philox4x32((0, 0, 1, 0), key)[0])


def _pack(code):
    """Per step the signs + 1 of all ranks ``[n, |A|]`` as one integer, two bits a rank."""
    return (code.astype(jnp.int64) << (2 * jnp.arange(code.shape[1]))).sum(axis=1)


def drawn_signs(u, params: Params, n_actions):
    """The teacher's sign for each rank ``k / (|A| - 1)`` of the acted action, from one
    uniform a step (``[n]``), packed (:func:`_pack`): +1 if ``u < P(+1)``, -1 if
    ``u < P(+1) + P(-1)``, else 0, with the probabilities of
    :func:`teachermodel.feedback.outcome_probabilities`. The step uses one rank's sign, whose
    law is that of :func:`teachermodel.feedback.respond` (the ranks of one step are coupled
    otherwise, which no step sees)."""
    grid = jnp.arange(n_actions) / (n_actions - 1)
    p_plus, p_minus, _ = feedback.outcome_probabilities(
        params.attributes, grid, params.kappa, n_actions
    )
    plus = u[:, None] < p_plus
    minus = ~plus & (u[:, None] < p_plus + p_minus)
    return _pack(1 + plus.astype(jnp.int64) - minus)


def responded_signs(noise, params: Params, n_actions):
    """The signs of :func:`teachermodel.feedback.respond` on ``noise`` (``[n]`` each) for
    every rank, packed as :func:`drawn_signs` (the replay of the reference's numbers)."""
    grid = jnp.arange(n_actions) / (n_actions - 1)
    wide = feedback.Noise(*(x[:, None] for x in noise))
    sign, _ = feedback.respond(
        wide, params.attributes, grid[None, :], params.kappa, params.delay_shape, n_actions
    )
    return _pack(sign + 1)


def prepare(
    tables, params: Params, agent, env, signs, z, *, n_actions, limit, step_seconds, delayed
):
    """The scan inputs of ``n`` steps, computed in bulk: everything that does not depend on
    what the agent does, one row ``[7]`` (float64, integers exact) a step.

    From the agent's uniforms ``agent [4, n]`` and the env's ``env [2, n]`` (outcome, reset):
    the random action if the step explores (``floor(u_a |A|)`` where ``u_e < epsilon``, else
    -1), the tie and sharing uniforms, the env outcome uniform, the state a reset after this
    step would draw (as ``categorical_sample``); the packed signs (:func:`drawn_signs`); with
    ``delayed`` the lag of a press from the normals ``z`` (``floor(delay / step_seconds)``
    clipped to ``limit``: any lag past the episode's end means "at the end"), else 0. A
    press's delay does not depend on its sign or rank: it comes from one ``respond`` a step
    whose teacher always presses (frequency 1, bias 1/2).
    """
    explore = jnp.where(agent[0] < params.epsilon, jnp.floor(agent[1] * n_actions), -1.0)
    lag = jnp.zeros_like(z)
    if delayed:
        always = params.attributes._replace(frequency=1.0, bias=0.5)
        silent = jnp.zeros_like(z)
        noise = feedback.Noise(silent, silent, silent, silent, z)
        _, delay = feedback.respond(noise, always, 1.0, params.kappa, params.delay_shape, n_actions)
        lag = jnp.floor(jnp.minimum(delay / step_seconds, limit))
    reset = first_above(tables[4], env[1])
    return jnp.stack(
        [
            explore,
            agent[2],
            agent[3],
            env[0],
            reset.astype(jnp.float64),
            signs.astype(jnp.float64),
            lag,
        ],
        axis=1,
    )


_PLUS, _COUNT, _KEY = 0, 12, 24  # bit fields of a ring-buffer slot (see `make_step`)
_EPISODE, _HIST = 2, 6  # in a run's integer vector (see `initial_carry`)


def make_step(
    tables, params: Params, *, n_actions, limit, width, delayed, episodes, trace, aware=False
):
    """The scan body of one run (closes over the env tables and the run's parameters); its
    inputs per step are those of :func:`prepare`. ``aware``: the teacher-aware rule
    (:mod:`teachermodel.training.engine.believe`) in place of the mean-of-arrivals update of
    H."""
    cum_prob, next_state, reward, terminated, _, rank_index = tables
    n_out = cum_prob.shape[1]
    a_n = n_actions
    ring = limit + 1  # slots: any pending arrival lies within [t, t + limit]
    key_base = 2 * limit  # unique key per (episode, arrival step <= 2 * limit - 1)
    field = (1 << _COUNT) - 1
    p = params
    zero = p.zero

    def step(carry, x):
        explore, u_tie, u_share, u_outcome = x[0], x[1], x[2], x[3]
        s_reset, signs, lag = (x[j].astype(jnp.int64) for j in (4, 5, 6))
        c = dict(carry)
        q, h, ints = c["q"], c["h"], c["ints"]
        s, t, e, presses, pend_cnt, pend_plus = (ints[j] for j in range(_HIST))
        active = e < episodes
        row = s * a_n
        qs = lax.dynamic_slice(q, (row,), (a_n,))
        hs = lax.dynamic_slice(h, (row,), (a_n,))
        share = u_share < p.sharing
        values = [
            jnp.where(share, hs[j], qs[j] + rounded(p.biasing * hs[j], zero)) for j in range(a_n)
        ]
        a = jnp.where(explore >= 0, explore.astype(jnp.int64), tie_pick(values, u_tie))
        # one value, computed once: unrolled, XLA would copy its ops into every user (some
        # after Q's in-place update, which then copies the table first)
        a = lax.optimization_barrier(a)
        i = row + a
        k = 0 if n_out == 1 else first_above(cum_prob[i], u_outcome)
        s2, r, term = next_state[i, k], reward[i, k], terminated[i, k]
        done = term | (t + 1 >= limit)
        sign = ((signs >> (2 * rank_index[i])) & 3) - 1
        pressed = sign != 0
        previous = ints[_HIST:]
        hist = jnp.concatenate([i[None], previous[:-1]]) if width > 1 else i[None]
        if delayed:
            # A slot packs (arrival key, presses, +1 presses) of one arrival step; the
            # barrier reads what arrives now before the slot is written in place.
            now, buffer = lax.optimization_barrier((c["ring"][t % ring], c["ring"]))
            here = (now >> _KEY) == e * key_base + t
            instant = pressed & (lag == 0)  # this step's own press, arriving at once
            arr_cnt = jnp.where(here, (now >> _COUNT) & field, 0) + instant
            arr_plus = jnp.where(here, now & field, 0) + (instant & (sign > 0))
            arrival = t + lag
            slot, key = arrival % ring, e * key_base + arrival
            old = buffer[slot]
            same = (old >> _KEY) == key
            count = jnp.where(same, (old >> _COUNT) & field, 0) + 1
            plus = jnp.where(same, old & field, 0) + (sign > 0)
            packed = (key << _KEY) | (count << _COUNT) | plus
            c["ring"] = buffer.at[slot].set(jnp.where(pressed & (lag > 0), packed, old))
            pend_cnt = pend_cnt + pressed
            pend_plus = pend_plus + (sign > 0)
            arr_cnt = jnp.where(done, pend_cnt, arr_cnt)
            arr_plus = jnp.where(done, pend_plus, arr_plus)
            arr_sum = 2 * arr_plus - arr_cnt
            pend_cnt = jnp.where(done, 0, pend_cnt - arr_cnt)
            pend_plus = jnp.where(done, 0, pend_plus - arr_plus)
        else:
            arr_sum, arr_cnt = sign, pressed.astype(jnp.int64)
        if aware:
            post, got = c["post"], c["got"]
            n = p.n_credit
            post, h = believe.silence(
                post, h, previous[n - 1], got[n - 1], p.outcome, active & (t >= n), zero, rounded
            )  # leaves the window
            got = jnp.concatenate([jnp.zeros(1), got[:-1]]) if width > 1 else jnp.zeros(1)
            valid = jnp.arange(width) <= t
            post, h, got = believe.window(
                post,
                h,
                got,
                hist,
                p.step_size,
                valid,
                jnp.where(active, arr_cnt, 0),
                (arr_sum + arr_cnt) // 2,
                active & done,
                n,
                p.outcome,
                zero,
                rounded,
            )
            c.update(post=post, got=got)
        else:
            net = arr_sum / jnp.maximum(arr_cnt, 1)
            credit = active & (arr_cnt > 0)
            for d in range(width):
                j = hist[d]
                hj = h[j]
                new = hj + rounded(p.step_size[d] * (net - hj), zero)
                h = h.at[j].set(jnp.where(credit & (d <= t), new, hj))
        after = lax.dynamic_slice(q, (s2 * a_n,), (a_n,))
        qmax = maximum([after[j] for j in range(a_n)])
        target = (r + rounded(p.shaping * h[i], zero)) + jnp.where(
            term, 0.0, rounded(p.gamma * qmax, zero)
        )
        qi = q[i]
        q = q.at[i].set(jnp.where(active, qi + rounded(p.alpha * (target - qi), zero), qi))
        ret = c["ret"] + r
        presses = presses + arr_cnt
        c["out"] = (
            c["out"]
            .at[e]
            .set(jnp.stack([ret, (t + 1).astype(ret.dtype), presses.astype(ret.dtype)]))
        )
        scalars = jnp.stack(
            [
                jnp.where(done, s_reset, s2),
                jnp.where(done, 0, t + 1),
                jnp.where(done & active, e + 1, e),
                jnp.where(done, 0, presses),
                pend_cnt,
                pend_plus,
            ]
        )
        c.update(q=q, h=h, ints=jnp.concatenate([scalars, hist]), ret=jnp.where(done, 0.0, ret))
        y = (s, a, r, sign, arr_cnt) if trace else None
        return c, y

    return step


def initial_carry(
    tables, params, s0, *, n_states, n_actions, limit, width, delayed, capacity, aware=False
):
    """A run's state before its first step: the tables, the episode results so far, the
    current episode's return, and one integer vector (state, step, episode, presses, pending
    presses and their +1s, then the ``width`` most recent table indices: one loop value, not
    nine), with the queue of delayed presses if ``delayed``, and with ``aware`` the rank
    posteriors (uniform) and the window's answered masses."""
    n = n_states * n_actions
    ints = jnp.zeros(_HIST + width, dtype=jnp.int64).at[0].set(s0)
    carry = {
        "q": jnp.full(n, params.q0, dtype=jnp.float64),
        "h": jnp.zeros(n),
        "ints": ints,
        "ret": jnp.float64(0.0),
        "out": jnp.zeros((capacity + 1, 3)),  # rows >= `episodes` take writes after the end
    }
    if delayed:
        carry["ring"] = jnp.full(limit + 1, -1, dtype=jnp.int64)  # key -1: empty
    if aware:
        carry["post"] = jnp.full((n, n_actions), 1.0 / n_actions)
        carry["got"] = jnp.zeros(width)
    return carry


def group(
    tables,
    params,
    keys,
    episodes,
    *,
    n_states,
    n_actions,
    limit,
    width,
    delayed,
    capacity,
    step_seconds,
    chunk,
    aware=False,
):
    """Train a group of runs one after the other (``lax.map``); per run a ``while_loop`` over
    chunks of ``chunk`` steps, each a ``scan`` over bulk-drawn noise, until ``episodes``
    (a traced number, at most the static ``capacity``: one compile serves many lengths).
    Returns per run ``out [capacity + 1, 3]`` (return, steps, presses per episode), Q, H."""
    static = dict(
        n_states=n_states,
        n_actions=n_actions,
        limit=limit,
        width=width,
        delayed=delayed,
        capacity=capacity,
        aware=aware,
    )

    def one(args):
        run_params, key = args
        s0 = first_above(tables[4], initial_uniform(key))
        carry = initial_carry(tables, run_params, s0, **static)
        step = make_step(
            tables,
            run_params,
            trace=False,
            n_actions=n_actions,
            limit=limit,
            width=width,
            delayed=delayed,
            episodes=episodes,
            aware=aware,
        )

        def body(state):
            carry, n = state
            u, z = draw(key, chunk, n * chunk)
            signs = drawn_signs(u[6], run_params, n_actions)
            xs = prepare(
                tables,
                run_params,
                u[:4],
                u[4:6],
                signs,
                z,
                n_actions=n_actions,
                limit=limit,
                step_seconds=step_seconds,
                delayed=delayed,
            )
            carry, _ = lax.scan(step, carry, xs)
            return carry, n + 1

        carry, _ = lax.while_loop(lambda st: st[0]["ints"][_EPISODE] < episodes, body, (carry, 0))
        out = carry["out"]
        return out, carry["q"], carry["h"]

    return lax.map(one, (params, keys))
