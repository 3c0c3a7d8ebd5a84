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
    return (post.at[j].set(jnp.where(update, row, post[j])),
            h.at[j].set(jnp.where(update, hj, h[j])))


def _put(rows, hs, same, row, hj, update):
    """Row ``row`` and H ``hj`` into every window slot of the same table entry (``same``)."""
    mask = same & update
    return jnp.where(mask[:, None], row[None, :], rows), jnp.where(mask, hj, hs)


def window(post, h, got, hist, credit, valid, count, n_plus, end, n, table, zero, rounded):
    """One step's presses and, where ``end``, the episode's silences, on the window ``hist
    [W]`` (newest first; the kernel ``credit [W]``, ``valid [W]`` the slots of this episode,
    ``n`` the kernel's length, ``got [W]`` the answered masses): ``count`` presses one after
    the other, the ``n_plus`` +1s first, then the silences newest first.

    The window's rows are gathered once, updated in a small loop (an update of one slot is
    copied to every slot of the same table entry, as the reference's in-place table
    updates), and written back: a loop over presses that carried the whole table measured
    300 times slower."""
    width = hist.shape[0]
    same = hist[:, None] == hist[None, :]
    rows, hs = post[hist], h[hist]

    def one_press(k, state):
        rows, hs, got = state
        like = jnp.where(k < n_plus, table[0], table[1])
        share = [jnp.where(valid[d], rounded(credit[d] * _dot(rows[d], like, zero, rounded),
                                             zero), 0.0) for d in range(width)]
        z = 0.0
        for d in range(width):
            z = z + share[d]
        some = z > 0.0
        safe = jnp.where(some, z, 1.0)
        for d in range(width):
            update = some & valid[d] & (credit[d] > 0.0)
            factor = rounded(credit[d] * like, zero) + (z - share[d])
            row, hj = _normalised(rounded(rows[d] * factor, zero), table, zero, rounded)
            rows, hs = _put(rows, hs, same[d], row, hj, update)
            got = got.at[d].set(jnp.where(update, got[d] + share[d] / safe, got[d]))
        return rows, hs, got

    rows, hs, got = lax.fori_loop(0, count, one_press, (rows, hs, got))
    for d in range(width):
        row, hj, applies = _silenced(rows[d], got[d], table, zero, rounded)
        rows, hs = _put(rows, hs, same[d], row, hj, end & valid[d] & (d < n) & applies)
    for d in range(width):  # slots of one entry hold the same values: any order
        post = post.at[hist[d]].set(rows[d])
        h = h.at[hist[d]].set(hs[d])
    return post, h, got
