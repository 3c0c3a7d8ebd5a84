"""The teacher-aware rule's updates in the JAX engine (one run's step, inside ``lax.scan``).

The same arithmetic as :mod:`teachermodel.training.aware` (the reference), term by term in
the same order, each product that enters a sum rounded first
(:func:`teachermodel.training.engine.loop.rounded`), so a replay of the reference's random
numbers gives its posterior, H and Q tables bit for bit. ``post [S*A, K]`` holds each
action's posterior over its rank, ``h [S*A]`` its expected rank less ½, ``table [4, K]`` the
believed ``P(+1 | k)``, ``P(-1 | k)``, ``P(none | k)`` and the ranks
(:func:`teachermodel.training.aware.outcome_table`).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

__all__ = ["silence", "window"]


def _dot(row, values, zero, rounded):
    total = 0.0
    for k in range(row.shape[0]):
        total = total + rounded(row[k] * values[k], zero)
    return total


def _normalised(new, table, zero, rounded):
    """``new`` renormalised, and its H (``Σ_k p(k) v_k``)."""
    total = 0.0
    for k in range(new.shape[0]):
        total = total + new[k]
    row = new / jnp.where(total > 0.0, total, 1.0)
    return row, _dot(row, table[3], zero, rounded)


def _silenced(row, answered, table, zero, rounded):
    """The row after the silence evidence of an action with answered mass ``answered``, its
    H, and whether the evidence applies (the mass is below 1)."""
    m = jnp.minimum(answered, 1.0)
    new = rounded(row * (m + rounded((1.0 - m) * table[2], zero)), zero)
    row, hj = _normalised(new, table, zero, rounded)
    return row, hj, m < 1.0


def silence(post, h, j, answered, table, update, zero, rounded):
    """The silence evidence of table row ``j`` with answered mass ``answered``, where
    ``update``."""
    row, hj, applies = _silenced(post[j], answered, table, zero, rounded)
    update = update & applies
    return (
        post.at[j].set(jnp.where(update, row, post[j])),
        h.at[j].set(jnp.where(update, hj, h[j])),
    )


def _put(rows, hs, same, row, hj, update):
    """Row ``row`` and H ``hj`` into every window slot of the same table entry (``same``)."""
    mask = same & update
    return jnp.where(mask[:, None], row[None, :], rows), jnp.where(mask, hj, hs)


def _sum(terms):
    total = 0.0
    for x in terms:
        total = total + x
    return total


def _press_one_by_one(state, like, same, credit, valid, table, zero, rounded):
    """A press on the window's rows, slot after slot (exact when a table entry fills
    several slots: each update is copied to all of them, as the reference's table)."""
    rows, hs, got, touched = state
    width = rows.shape[0]
    share = jnp.where(
        valid,
        rounded(
            credit * _sum(rounded(rows[:, k] * like[k], zero) for k in range(rows.shape[1])), zero
        ),
        0.0,
    )
    z = _sum(share[d] for d in range(width))
    safe = jnp.where(z > 0.0, z, 1.0)

    def slot(d, state):  # a loop, not unrolled: this path is rare, and compiles W times smaller
        rows, hs, got, touched = state
        update = (z > 0.0) & valid[d] & (credit[d] > 0.0)
        factor = rounded(credit[d] * like, zero) + (z - share[d])
        row, hj = _normalised(rounded(rows[d] * factor, zero), table, zero, rounded)
        rows, hs = _put(rows, hs, same[d], row, hj, update)
        got = got.at[d].set(jnp.where(update, got[d] + share[d] / safe, got[d]))
        return rows, hs, got, touched.at[d].set(touched[d] | update)

    return lax.fori_loop(0, width, slot, (rows, hs, got, touched))


def _press_at_once(state, like, credit, valid, table, zero, rounded):
    """The same press when every updated slot is its own table entry: all slots at once
    (the same operations, element by element)."""
    rows, hs, got, touched = state
    n_ranks = rows.shape[1]
    dots = _sum(rounded(rows[:, k] * like[k], zero) for k in range(n_ranks))
    share = jnp.where(valid, rounded(credit * dots, zero), 0.0)
    z = _sum(share[d] for d in range(rows.shape[0]))
    update = (z > 0.0) & valid & (credit > 0.0)
    factor = rounded(credit[:, None] * like[None, :], zero) + (z - share)[:, None]
    new = rounded(rows * factor, zero)
    total = _sum(new[:, k] for k in range(n_ranks))
    row = new / jnp.where(update, total, 1.0)[:, None]
    hj = _sum(rounded(row[:, k] * table[3][k], zero) for k in range(n_ranks))
    got = jnp.where(update, got + share / jnp.where(z > 0.0, z, 1.0), got)
    return (jnp.where(update[:, None], row, rows), jnp.where(update, hj, hs), got, touched | update)


def window(post, h, got, hist, credit, valid, count, n_plus, end, n, table, zero, rounded):
    """One step's presses and, where ``end``, the episode's silences, on the window ``hist
    [W]`` (newest first; the kernel ``credit [W]``, ``valid [W]`` the slots of this episode,
    ``n`` the kernel's length, ``got [W]`` the answered masses): ``count`` presses one after
    the other, the ``n_plus`` +1s first, then the silences newest first.

    The window's rows are gathered once, updated in a small loop and the updated ones
    written back (a loop over presses that carried the whole table measured 300 times
    slower). A press updates all slots at once unless one table entry fills several
    updated slots (a state-action repeated within the window), where it goes slot by slot
    as the reference does."""
    width = hist.shape[0]
    same = hist[:, None] == hist[None, :]
    can = valid & (credit > 0.0)
    repeated = jnp.any(same & ~jnp.eye(width, dtype=bool) & can[:, None] & can[None, :])
    state = (post[hist], h[hist], got, jnp.zeros(width, dtype=bool))

    def presses(step):
        def body(k, state):
            return step(state, jnp.where(k < n_plus, table[0], table[1]))

        return lambda state: lax.fori_loop(0, count, body, state)

    state = lax.cond(
        repeated,
        presses(
            lambda st, like: _press_one_by_one(st, like, same, credit, valid, table, zero, rounded)
        ),
        presses(lambda st, like: _press_at_once(st, like, credit, valid, table, zero, rounded)),
        state,
    )

    def silence_slot(d, state):
        rows, hs, got, touched = state
        row, hj, applies = _silenced(rows[d], got[d], table, zero, rounded)
        update = valid[d] & (d < n) & applies
        rows, hs = _put(rows, hs, same[d], row, hj, update)
        return rows, hs, got, touched.at[d].set(touched[d] | update)

    rows, hs, got, touched = lax.cond(
        end, lambda state: lax.fori_loop(0, width, silence_slot, state), lambda state: state, state
    )
    at = jnp.where(touched, hist, post.shape[0])  # untouched slots: out of range, dropped
    return (post.at[at].set(rows, mode="drop"), h.at[at].set(hs, mode="drop"), got)
