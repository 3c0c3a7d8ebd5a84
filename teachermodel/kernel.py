"""The per-run JAX kernel of :mod:`teachermodel.engine`: one Q-TAMER run as a scan.

``group`` trains a group of runs one after another (``lax.map``); each run is a
``lax.while_loop`` over chunks of steps, each chunk a ``lax.scan`` of ``make_step`` over
bulk-drawn, agent-independent noise (``draw``). The semantics are those of
:class:`teachermodel.qtamer.QTamer` in :func:`teachermodel.reference.train`; the engine's
docstring says how they are kept identical.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from teachermodel import feedback

__all__ = ["Params", "draw", "first_above", "group", "initial_carry", "make_step", "prepare"]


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
    step_size: object  # [W] h_alpha * c[d]
    zero: object  # int 0, unknown to the compiler (see `rounded`)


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


def tie_pick(values, u):
    """The ``floor(u * n)``-th of the ``n`` maxima of ``values`` (as ``QTamer.act``)."""
    best = values == values.max()
    k = jnp.floor(u * best.sum()).astype(jnp.int64)
    return jnp.argmax(jnp.cumsum(best) > k)


def prepare(tables, params: Params, u_agent, u_env, noise, *, n_actions, limit, step_seconds):
    """The scan inputs of ``n`` steps, computed in bulk from their noise: everything that
    does not depend on what the agent does.

    - the agent's four uniforms ``[n, 4]`` and the env outcome uniform ``[n]``;
    - the state a reset after this step would draw (``[n]``, as ``categorical_sample``);
    - the teacher's sign for each possible rank ``k / (|A| - 1)`` of the acted action,
      ``[n, |A|]`` (:func:`teachermodel.feedback.respond` on all ranks at once: the step only
      looks its rank's column up), and the lag of a press, ``floor(delay / step_seconds)``
      clipped to ``limit`` (any lag past the episode's end means "at the end").
    """
    init_cum = tables[4]
    grid = jnp.arange(n_actions) / (n_actions - 1)
    wide = feedback.Noise(*(x[:, None] for x in noise))
    sign, delay = feedback.respond(wide, params.attributes, grid[None, :], params.kappa,
                                   params.delay_shape, n_actions)
    lag = jnp.floor(jnp.minimum(delay.max(axis=1) / step_seconds, limit)).astype(jnp.int64)
    reset = jax.vmap(first_above, in_axes=(None, 0))(init_cum, u_env[:, 1])
    return u_agent, u_env[:, 0], reset, sign.astype(jnp.int64), lag


_PLUS, _COUNT, _KEY = 0, 12, 24  # bit fields of a ring-buffer slot (see `make_step`)


def make_step(tables, params: Params, *, n_actions, limit, width, delayed, episodes, trace):
    """The scan body of one run (closes over the env tables and the run's parameters); its
    inputs per step are those of :func:`prepare`."""
    cum_prob, next_state, reward, terminated, _, rank_index = tables
    n_out = cum_prob.shape[1]
    a_n = n_actions
    ring = limit + 1  # slots: any pending arrival lies within [t, t + limit]
    key_base = 2 * limit  # unique key per (episode, arrival step <= 2 * limit - 1)
    field = (1 << _COUNT) - 1
    p = params
    zero = p.zero

    def step(carry, x):
        u_agent, u_outcome, s_reset, signs, lag = x
        c = dict(carry)
        q, h, s, t, e = c["q"], c["h"], c["s"], c["t"], c["e"]
        active = e < episodes
        row = s * a_n
        qs = lax.dynamic_slice(q, (row,), (a_n,))
        hs = lax.dynamic_slice(h, (row,), (a_n,))
        values = jnp.where(u_agent[3] < p.sharing, hs, qs + rounded(p.biasing * hs, zero))
        a = jnp.where(
            u_agent[0] < p.epsilon,
            jnp.floor(u_agent[1] * a_n).astype(jnp.int64),
            tie_pick(values, u_agent[2]),
        )
        i = row + a
        k = 0 if n_out == 1 else first_above(cum_prob[i], u_outcome)
        s2, r, term = next_state[i, k], reward[i, k], terminated[i, k]
        done = term | (t + 1 >= limit)
        sign = signs[rank_index[i]]
        pressed = sign != 0
        hist = jnp.concatenate([i[None], c["hist"][:-1]]) if width > 1 else i[None]
        if delayed:
            # A slot packs (arrival key, presses, +1 presses) of one arrival step.
            buffer = c["ring"]
            now = buffer[t % ring]  # what arrives now from earlier steps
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
            pend_cnt = c["pend_cnt"] + pressed
            pend_plus = c["pend_plus"] + (sign > 0)
            arr_cnt = jnp.where(done, pend_cnt, arr_cnt)
            arr_plus = jnp.where(done, pend_plus, arr_plus)
            arr_sum = 2 * arr_plus - arr_cnt
            c["pend_cnt"] = jnp.where(done, 0, pend_cnt - arr_cnt)
            c["pend_plus"] = jnp.where(done, 0, pend_plus - arr_plus)
        else:
            arr_sum, arr_cnt = sign, pressed.astype(jnp.int64)
        net = arr_sum / jnp.maximum(arr_cnt, 1)
        credit = active & (arr_cnt > 0)
        for d in range(width):
            j = hist[d]
            hj = h[j]
            new = hj + rounded(p.step_size[d] * (net - hj), zero)
            h = h.at[j].set(jnp.where(credit & (d <= t), new, hj))
        qmax = lax.dynamic_slice(q, (s2 * a_n,), (a_n,)).max()
        target = (r + rounded(p.shaping * h[i], zero)) + jnp.where(
            term, 0.0, rounded(p.gamma * qmax, zero)
        )
        qi = q[i]
        q = q.at[i].set(jnp.where(active, qi + rounded(p.alpha * (target - qi), zero), qi))
        ret = c["ret"] + r
        presses = c["presses"] + arr_cnt
        c["out"] = c["out"].at[e].set(jnp.stack([ret, (t + 1).astype(ret.dtype),
                                                 presses.astype(ret.dtype)]))
        c.update(
            q=q, h=h, hist=hist,
            s=jnp.where(done, s_reset, s2),
            t=jnp.where(done, 0, t + 1),
            e=jnp.where(done & active, e + 1, e),
            ret=jnp.where(done, 0.0, ret),
            presses=jnp.where(done, 0, presses),
        )
        y = (s, a, r, sign, arr_cnt) if trace else None
        return c, y

    return step


def initial_carry(tables, params, s0, *, n_states, n_actions, limit, width, delayed, capacity):
    n = n_states * n_actions
    carry = {
        "q": jnp.full(n, params.q0, dtype=jnp.float64),
        "h": jnp.zeros(n),
        "s": jnp.asarray(s0, dtype=jnp.int64),
        "t": jnp.int64(0),
        "e": jnp.int64(0),
        "ret": jnp.float64(0.0),
        "presses": jnp.int64(0),
        "hist": jnp.zeros(width, dtype=jnp.int64),
        "out": jnp.zeros((capacity + 1, 3)),  # rows >= `episodes` take writes after the end
    }
    if delayed:
        carry.update(
            ring=jnp.full(limit + 1, -1, dtype=jnp.int64),  # key -1: empty
            pend_cnt=jnp.int64(0),
            pend_plus=jnp.int64(0),
        )
    return carry


def draw(key, n):
    """The agent-independent noise of ``n`` steps, in bulk: six uniforms per step for the
    agent and the env (one call, laid out ``[6, n]``) and the teacher's
    :func:`teachermodel.feedback.draw_noise`."""
    k_steps, k_teacher = jax.random.split(key)
    u = jax.random.uniform(k_steps, (6, n))
    return u[:4].T, u[4:].T, feedback.draw_noise(k_teacher, (n,))


def group(tables, params, keys, episodes, *, n_states, n_actions, limit, width, delayed, capacity,
           step_seconds, chunk):
    """Train a group of runs one after the other (``lax.map``); per run a ``while_loop`` over
    chunks of ``chunk`` steps, each a ``scan`` over bulk-drawn noise, until ``episodes``
    (a traced number, at most the static ``capacity``: one compile serves many lengths).
    Returns per run ``out [capacity + 1, 3]`` (return, steps, presses per episode), Q, H."""
    static = dict(n_states=n_states, n_actions=n_actions, limit=limit, width=width,
                  delayed=delayed, capacity=capacity)

    def one(args):
        run_params, key = args
        k_init, k_steps = jax.random.split(key)
        s0 = first_above(tables[4], jax.random.uniform(k_init))
        carry = initial_carry(tables, run_params, s0, **static)
        step = make_step(tables, run_params, trace=False, n_actions=n_actions, limit=limit,
                         width=width, delayed=delayed, episodes=episodes)

        def body(state):
            carry, n = state
            xs = prepare(tables, run_params, *draw(jax.random.fold_in(k_steps, n), chunk),
                         n_actions=n_actions, limit=limit, step_seconds=step_seconds)
            carry, _ = lax.scan(step, carry, xs)
            return carry, n + 1

        carry, _ = lax.while_loop(lambda st: st[0]["e"] < episodes, body, (carry, 0))
        out = carry["out"]
        return out, carry["q"], carry["h"]

    return lax.map(one, (params, keys))
