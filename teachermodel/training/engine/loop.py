"""The per-run JAX loop of :mod:`teachermodel.training.engine`: one Q-TAMER run as a scan.

``group`` trains a group of runs one after another (``lax.map``); each run is a
``lax.while_loop`` over chunks of steps, each chunk a ``lax.scan`` of ``make_step`` over
bulk-drawn, agent-independent inputs (:mod:`teachermodel.training.engine.inputs`). The
semantics are those of :class:`teachermodel.training.qtamer.QTamer` in
:func:`teachermodel.training.reference.train`; the engine's docstring says how they are kept
identical.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import lax

from teachermodel import feedback
from teachermodel.training.engine import believe
from teachermodel.training.engine.inputs import (
    draw,
    drawn_signs,
    first_above,
    initial_uniform,
    prepare,
)

__all__ = ["Params", "group", "initial_carry", "make_step", "maximum", "rounded", "tie_pick"]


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
    fade: object  # the aware rule's factor of a Q value's initial share per update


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


_PLUS, _COUNT, _KEY = 0, 12, 24  # bit fields of a ring-buffer slot (see `make_step`)
_EPISODE, _HIST = 2, 6  # in a run's integer vector (see `initial_carry`)


def make_step(
    tables, params: Params, *, n_actions, limit, width, delayed, episodes, trace, aware=False
):
    """The scan body of one run (closes over the env tables and the run's parameters); its
    inputs per step are those of :func:`~teachermodel.training.engine.inputs.prepare`.
    ``aware``: the teacher-aware rule (:mod:`teachermodel.training.engine.believe`) in place
    of the mean-of-arrivals update of H."""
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
        weight = p.biasing
        if aware:  # H's weight fades as Q's initial values wash out (`aware`, "Policy and Q")
            fs = lax.dynamic_slice(c["fresh"], (row,), (a_n,))
            weight = p.biasing * (sum(fs[j] for j in range(a_n)) / a_n)
        values = [
            jnp.where(share, hs[j], qs[j] + rounded(weight * hs[j], zero)) for j in range(a_n)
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
            fresh = c["fresh"]
            kept = jnp.where(active, fresh[i] * p.fade, fresh[i])
            c.update(post=post, got=got, fresh=fresh.at[i].set(kept))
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
    posteriors (uniform), the window's answered masses and each Q value's share of its
    initial value (1)."""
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
        carry["fresh"] = jnp.ones(n)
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
