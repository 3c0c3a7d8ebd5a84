"""Philox4x32-10 (Salmon et al. 2011, Random123) in ``jax.numpy``: the engine's random bits.

A counter-based generator: block ``philox4x32(counter, key)`` is a keyed bijection of a
128-bit counter, so any block of any stream is computed directly, in bulk, without state.
It is the generator of cuRAND and TensorFlow's stateless ops, passes BigCrush, and on
XLA:CPU it costs a fraction of ``jax.random``'s threefry (whose rounds XLA runs as a
``while`` loop over the whole array): ten rounds of one 32 × 32 → 64-bit multiply per word
pair, elementwise, which XLA fuses into one loop. The tests check it against Random123's
known answers (``tests/kat_vectors``).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["STREAM", "philox4x32", "to_unit"]

STREAM = "philox4x32-10"
"""The engine's random stream: part of the resume keys of
`teachermodel.training.sweep.train_conditions` and
`teachermodel.training.robustness.train_population`, so runs stored under another stream are
trained again, not mixed in."""

_M0, _M1 = 0xD2511F53, 0xCD9E8D57  # round multipliers
_W0, _W1 = 0x9E3779B9, 0xBB67AE85  # key schedule (Weyl) increments


def philox4x32(counter, key, rounds: int = 10):
    """The Philox4x32 block of ``counter`` (four ``uint32`` arrays that broadcast) under
    ``key`` (two ``uint32`` arrays or scalars). Returns four ``uint32`` arrays."""
    u32, u64 = jnp.uint32, jnp.uint64
    c0, c1, c2, c3 = (jnp.asarray(c, dtype=u32) for c in counter)
    k0, k1 = (jnp.asarray(k, dtype=u32) for k in key)
    for r in range(rounds):
        if r:
            k0, k1 = k0 + u32(_W0), k1 + u32(_W1)
        p0 = c0.astype(u64) * u64(_M0)
        p1 = c2.astype(u64) * u64(_M1)
        c0, c1, c2, c3 = (
            (p1 >> 32).astype(u32) ^ c1 ^ k0,
            p1.astype(u32),
            (p0 >> 32).astype(u32) ^ c3 ^ k1,
            p0.astype(u32),
        )
    return c0, c1, c2, c3


def to_unit(bits):
    """``uint32`` bits as float64 uniforms in ``[0, 1)``: ``bits / 2**32`` (exact)."""
    return bits.astype(jnp.float64) * (1.0 / 4294967296.0)
