"""A batch of training runs in the engine: :func:`train` deals runs out to the CPU devices in
rounds, each round one compiled ``shard_map`` program whose shards run their runs one after
another (:func:`teachermodel.training.engine.loop.group`); :class:`Runs` is what comes back.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel import runtime
from teachermodel.training.engine import loop
from teachermodel.training.engine.parameters import credit, run_parameters, uses_aware
from teachermodel.training.engine.tables import Task, device_tables
from teachermodel.training.qtamer import QTamerConfig, credit_weights
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import STEP_SECONDS

__all__ = ["Runs", "capacity", "seed_keys", "train", "train_by_width"]


class Runs(NamedTuple):
    """Results of ``R`` runs: per run and episode its return, length and presses received;
    the final tables."""

    returns: np.ndarray  # [R, episodes] float
    steps: np.ndarray  # [R, episodes] int
    presses: np.ndarray  # [R, episodes] int
    q: np.ndarray  # [R, n_states, n_actions]
    h: np.ndarray  # [R, n_states, n_actions]


@functools.lru_cache(maxsize=16)
def _sharded(mesh, static: tuple):
    """``loop.group`` on every device of ``mesh`` at once (runs split along the first axis):
    one program, compiled once for all devices."""
    from jax.sharding import PartitionSpec

    body = partial(loop.group, **dict(static))
    runs = PartitionSpec("runs")
    whole = PartitionSpec()
    return jax.jit(
        jax.shard_map(
            body, mesh=mesh, in_specs=(whole, runs, runs, whole), out_specs=runs, check_vma=False
        )
    )


def capacity(episodes: int) -> int:
    """The compiled episode capacity: a power of two >= ``episodes`` (at least 64), so
    runs of other lengths reuse one compiled program."""
    return max(64, 1 << (int(episodes) - 1).bit_length())


def seed_keys(seeds: Sequence[int]) -> np.ndarray:
    """The Philox keys ``uint32 [R, 2]`` of run seeds (64-bit integers: low word, high word)."""
    bits = np.asarray(seeds, dtype=np.int64).view(np.uint64)
    return np.stack([bits & 0xFFFFFFFF, bits >> 32], axis=1).astype(np.uint32)


def _stack(items: Sequence[loop.Params]) -> loop.Params:
    return jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *items)


def train(
    t: Task,
    teachers: Sequence[SimulatedTeacher | None],
    seeds: Sequence[int],
    episodes: int,
    config: QTamerConfig | Sequence[QTamerConfig] | None = None,
    *,
    step_seconds: float = STEP_SECONDS,
    chunk: int = 2048,
    group: int = 4,
    callback: Callable[[list[int], Runs], None] | None = None,
    width: int | None = None,
) -> Runs:
    """Train run ``r`` with teacher ``teachers[r]`` (``None``: no teacher) and ``seeds[r]``.

    ``config``: one :class:`QTamerConfig` for all runs or one per run (without a teacher the
    agent is plain Q-learning whatever the rule). Teachers with and without delay run in two
    kernels (the second needs no queue of pending presses). Each kernel's runs are dealt out
    to the CPU devices (``teachermodel.configure(cpu_devices=…)``) in turn and go in rounds of
    ``group`` runs per device, each round one ``shard_map`` program (compiled once for all devices)
    whose shards run a ``lax.map`` over their runs. ``callback(indices, runs)`` is called after each
    round, in order, with the indices of its runs and their results, so a caller can store them or
    show progress. Returns all runs' results in the order of the runs. Results depend only on each
    run's teacher, config and seed, not on grouping or devices.
    ``width``: compile the kernels for credit kernels of at least this many steps (default:
    the longest of the runs; wider only pads with zero step sizes, the results are the same),
    so callers with varying teachers can reuse a few compiled programs.
    """
    runtime.ensure_configured()  # the engine's tables and draws are float64
    n_runs = len(teachers)
    if t.n_actions > 26:  # the signs of all ranks share one float64 of a step's inputs
        raise ValueError(f"the JAX engine takes at most 26 actions, the task has {t.n_actions}")
    if chunk < 2 or chunk % 2:
        raise ValueError(f"chunk must be even (normals come in pairs), got {chunk}")
    if len(seeds) != n_runs:
        raise ValueError(f"{n_runs} teachers but {len(seeds)} seeds")
    configs = [config or QTamerConfig()] * n_runs if not isinstance(config, Sequence) else config
    if len(configs) != n_runs:
        raise ValueError(f"{n_runs} runs but {len(configs)} configs")
    for teacher in teachers:
        if teacher is not None and teacher.n_actions != t.n_actions:
            raise ValueError(
                f"a teacher for {teacher.n_actions} actions, the task has {t.n_actions}"
            )
    pairs = list(zip(teachers, configs, strict=True))
    # one kernel per (delayed teacher, aware rule): runs of one kernel share a program
    kinds = [(tc is not None and tc.attributes.delay > 0.0, uses_aware(tc, c)) for tc, c in pairs]
    widths = {}  # per kernel: the longest credit kernel of its runs
    for (tc, c), k in zip(pairs, kinds, strict=True):
        n = credit(tc, c, step_seconds).size
        widths[k] = max(widths.get(k, 1), n, int(width or 1))
    built = [
        run_parameters(tc, c, widths[k], step_seconds, t.n_actions)[0]
        for (tc, c), k in zip(pairs, kinds, strict=True)
    ]
    if t.limit >= 4095 and any(d for d, _ in kinds):
        raise ValueError("delayed teachers need an episode step limit below 4095")
    static = dict(
        n_states=t.n_states,
        n_actions=t.n_actions,
        limit=t.limit,
        capacity=capacity(episodes),
        step_seconds=float(step_seconds),
        chunk=int(chunk),
    )
    n_episodes = jnp.asarray(int(episodes), dtype=jnp.int64)
    out = np.zeros((n_runs, episodes, 3))
    q = np.zeros((n_runs, t.n_states * t.n_actions))
    h = np.zeros_like(q)
    devices = jax.devices("cpu")
    n_dev = len(devices)
    mesh = jax.sharding.Mesh(np.array(devices), ("runs",))
    tables = device_tables(t)
    pending = []
    # Rounds of `group` runs per device: one program for all devices, dispatched at once
    # (JAX runs them asynchronously, each device through its own queue of shards).
    for k_delayed, k_aware in [(d, a) for d in (True, False) for a in (False, True)]:
        idx = [r for r in range(n_runs) if kinds[r] == (k_delayed, k_aware)]
        if not idx:
            continue
        kind = dict(static, delayed=k_delayed, aware=k_aware, width=widths[k_delayed, k_aware])
        fn = _sharded(mesh, tuple(sorted(kind.items())))
        per_dev = [idx[d::n_dev] for d in range(n_dev)]  # interleaved, for balance
        for k in range(-(-max(map(len, per_dev)) // group)):
            slots, padded = [], []
            for d in range(n_dev):
                mine = per_dev[d][k * group : (k + 1) * group]
                slots += [(d * group + j, r) for j, r in enumerate(mine)]
                padded += mine + [(mine or idx)[-1]] * (group - len(mine))  # pad: repeat
            params = _stack([built[r] for r in padded])
            keys = seed_keys([seeds[r] for r in padded])
            pending.append((slots, fn(tables, params, keys, n_episodes)))
    for slots, result in pending:
        result = [np.asarray(x) for x in jax.block_until_ready(result)]
        at, members = [j for j, _ in slots], [r for _, r in slots]
        out[members] = result[0][at, :episodes]
        q[members], h[members] = result[1][at], result[2][at]
        if callback is not None:
            callback(members, _runs(out[members], q[members], h[members], t))
    return _runs(out, q, h, t)


def train_by_width(
    t: Task,
    teachers,
    seeds,
    episodes: int,
    config: QTamerConfig,
    *,
    step_seconds: float = STEP_SECONDS,
) -> Runs:
    """:func:`train` on groups of teachers whose credit kernels round up to the same power of
    two (its ``width``), so that a few compiled programs serve batches of varying teachers;
    the results are those of one call (without the final tables: ``q`` and ``h`` are
    ``None``)."""
    buckets: dict[int, list[int]] = {}
    for r, teacher in enumerate(teachers):
        n = 1 if teacher is None else credit_weights(config, teacher, step_seconds).size
        buckets.setdefault(1 << max(n - 1, 1).bit_length(), []).append(r)
    parts = {
        w: train(
            t,
            [teachers[r] for r in rs],
            [seeds[r] for r in rs],
            episodes,
            config,
            step_seconds=step_seconds,
            width=w,
        )
        for w, rs in buckets.items()
    }
    out = {f: np.zeros((len(teachers), episodes)) for f in ("returns", "steps", "presses")}
    for w, rs in buckets.items():
        for f in out:
            out[f][rs] = getattr(parts[w], f)
    return Runs(
        out["returns"], out["steps"].astype(np.int64), out["presses"].astype(np.int64), None, None
    )


def _runs(out, q, h, t: Task) -> Runs:
    shape = (len(out), t.n_states, t.n_actions)
    return Runs(
        out[..., 0],
        out[..., 1].astype(np.int64),
        out[..., 2].astype(np.int64),
        q.reshape(shape),
        h.reshape(shape),
    )
