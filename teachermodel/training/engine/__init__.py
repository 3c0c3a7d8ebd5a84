"""The vectorised Q-TAMER engine: many training runs in one jitted JAX computation.

Same semantics as the reference loop (:func:`teachermodel.training.reference.train`, agent
:class:`teachermodel.training.qtamer.QTamer`, teacher
:class:`teachermodel.training.wrappers.FeedbackWrapper`), step for step: the env moves by its
transition table (:func:`teachermodel.envs.transition_table`, an outcome drawn as
``categorical_sample`` does, one uniform per step and one per reset), the teacher answers by
:func:`teachermodel.feedback.respond` on the action's rank, a press of delay δ arrives ``floor(δ /
step_seconds)`` steps later, presses pending at an episode's end arrive with its final step, and the
agent decides from four uniforms per step. Given the reference's random numbers the engine
reproduces its run exactly (:func:`replay`, used by the tests): products that enter sums are rounded
as NumPy rounds them (:func:`teachermodel.training.engine.loop.rounded`); only the teacher's delay,
computed by ``respond`` in XLA, may differ from NumPy's in its last bit, which moves a press to
another step only when δ / step_seconds lies within that bit of an integer.

How it is fast (the loop is :mod:`teachermodel.training.engine.loop`). One run is a
``lax.while_loop`` over chunks of ``chunk`` steps, each a ``lax.scan`` whose inputs are all the
agent-independent random numbers of the chunk (agent and env uniforms, the teacher's answer
to every rank and the lag of a press), drawn in bulk; a group of runs is a ``lax.map``
(sequential runs keep each run's tables in place; ``vmap`` measured slower). Per step only
a handful of table entries change (one Q entry, ``w + 1`` H entries, two slots of the queue
of delayed presses); teachers without delay get a loop without that queue. Runs are dealt
out to all CPU devices, one ``shard_map`` program compiled once: call
``teachermodel.configure(cpu_devices=os.cpu_count())`` before JAX starts (the CLI does) to
get one device per core.

Randomness: run ``r`` draws from the Philox4x32-10 stream keyed by ``seed_r`` only
(:mod:`teachermodel.training.engine.philox`; step ``g``'s numbers are the two blocks of counter
``(g, 0…1, 0, 0)``, uniforms of 32 bits, see :func:`teachermodel.training.engine.loop.draw`), so
runs with the same seed share their env, agent and teacher noise across conditions (common random
numbers). The numbers are not those of the reference loop (which uses NumPy generators), and the
teacher's sign comes from one uniform against the probabilities of
:func:`teachermodel.feedback.outcome_probabilities` rather than from ``respond``'s four (the same
law for the one rank a step answers); the two agree in distribution, and exactly under
:func:`replay`, which answers by ``respond`` on the reference's numbers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from teachermodel import feedback, runtime
from teachermodel.training import aware as believing
from teachermodel.training.engine import loop
from teachermodel.training.qtamer import QTamerConfig, credit_weights
from teachermodel.training.teacher import SimulatedTeacher

__all__ = [
    "STREAM",
    "Runs",
    "StepNoise",
    "Task",
    "replay",
    "task",
    "train",
]

STREAM = "philox4x32-10"
"""The engine's random stream: part of the resume keys of
`teachermodel.training.sweep.train_conditions` and
`teachermodel.training.robustness.train_population`, so runs stored under another stream are trained
again, not
mixed in."""


@dataclass(frozen=True, eq=False)
class Task:
    """A tabular env and its teacher ranks, flattened for the engine (index ``s * A + a``).

    cum_prob [S*A, K] cumulative outcome probabilities; next_state, reward, terminated
    [S*A, K]; init_cum [S] cumulative initial-state distribution; rank [S*A] the teacher's
    rank of each action; limit: the episode step limit (required).
    """

    cum_prob: np.ndarray
    next_state: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    init_cum: np.ndarray
    rank: np.ndarray
    n_states: int
    n_actions: int
    limit: int
    env_id: str | None = None


def task(env, q: np.ndarray | None = None, limit: int | None = None) -> Task:
    """The engine's :class:`Task` of ``env`` (an env or a registered id).

    ``q``: the values the teacher ranks actions by (default ``envs.q_star(env)``); ``limit``:
    the step limit (default the registered ``max_episode_steps``; the engine needs one).
    """
    from teachermodel import envs

    env = envs.tables.make_env(env)
    table = envs.transition_table(env)
    q = envs.q_star(env) if q is None else np.asarray(q, dtype=float)
    rank, _ = envs.action_ranks(q)
    limit = table.max_episode_steps if limit is None else int(limit)
    if limit is None or limit < 1:
        raise ValueError("the JAX engine needs an episode step limit (max_episode_steps)")
    s, a, k = table.prob.shape
    spec = getattr(env, "spec", None)
    return Task(
        cum_prob=np.cumsum(table.prob, axis=-1).reshape(s * a, k),
        next_state=table.next_state.reshape(s * a, k),
        reward=table.reward.reshape(s * a, k).astype(float),
        terminated=table.terminated.reshape(s * a, k),
        init_cum=np.cumsum(table.initial),
        rank=rank.reshape(s * a).astype(float),
        n_states=s,
        n_actions=a,
        limit=int(limit),
        env_id=None if spec is None else spec.id,
    )


class StepNoise(NamedTuple):
    """The random numbers of a run, per step ``[G, ...]`` (see :func:`replay`).

    agent [G, 4]: explore, random action, tie, sharing uniforms (as ``QTamer.act``);
    env [G, 2]: the step's outcome uniform and the uniform of the reset that follows an
    episode's end; teacher: :class:`teachermodel.feedback.Noise` of shape [G];
    initial: the uniform of the first reset (a scalar).
    """

    agent: np.ndarray
    env: np.ndarray
    teacher: feedback.Noise
    initial: float


class Runs(NamedTuple):
    """Results of ``R`` runs: per run and episode its return, length and presses received;
    the final tables."""

    returns: np.ndarray  # [R, episodes] float
    steps: np.ndarray  # [R, episodes] int
    presses: np.ndarray  # [R, episodes] int
    q: np.ndarray  # [R, n_states, n_actions]
    h: np.ndarray  # [R, n_states, n_actions]


_NO_TEACHER = feedback.PERFECT_ORACLE._replace(frequency=0.0)  # never presses


def _credit(teacher, config: QTamerConfig, step_seconds: float) -> np.ndarray:
    """The run's credit kernel (no teacher: no presses, the kernel is irrelevant: ``[1]``)."""
    return np.ones(1) if teacher is None else credit_weights(config, teacher, step_seconds)


def _aware(teacher, config: QTamerConfig) -> bool:
    """Whether a run uses the teacher-aware kernel (without a teacher: plain Q-learning)."""
    return teacher is not None and config.rule == "aware"


def _params(
    teacher: SimulatedTeacher | None, config: QTamerConfig, width: int, step_seconds: float,
    n_actions: int,
) -> tuple[loop.Params, bool]:
    credit = _credit(teacher, config, step_seconds)
    step_size = np.zeros(width)
    aware = _aware(teacher, config)
    step_size[: credit.size] = credit if aware else config.h_alpha * credit
    table = believing.outcome_table(config.believed(teacher) if aware else None, n_actions)
    if teacher is None:
        attrs, kappa, shape, delayed = _NO_TEACHER, np.inf, 0.0, False
    else:
        attrs, kappa, shape = teacher.attributes, teacher.kappa, teacher.delay_shape
        delayed = attrs.delay > 0.0
    shaping, biasing, sharing = config.coefficients if teacher is not None else (0.0,) * 3
    params = loop.Params(
        feedback.Attributes(*(float(v) for v in attrs)), float(kappa), float(shape),
        shaping, biasing, sharing, config.alpha, config.gamma, config.epsilon, config.q0,
        step_size, np.int64(0), table, np.int64(credit.size),
    )
    return params, delayed


@functools.lru_cache(maxsize=16)
def _sharded(mesh, static: tuple):
    """``loop.group`` on every device of ``mesh`` at once (runs split along the first axis):
    one program, compiled once for all devices."""
    from jax.sharding import PartitionSpec

    body = partial(loop.group, **dict(static))
    runs = PartitionSpec("runs")
    whole = PartitionSpec()
    return jax.jit(jax.shard_map(body, mesh=mesh, in_specs=(whole, runs, runs, whole),
                                 out_specs=runs, check_vma=False))


def _capacity(episodes: int) -> int:
    """The compiled episode capacity: a power of two >= ``episodes`` (at least 64), so
    runs of other lengths reuse one compiled program."""
    return max(64, 1 << (int(episodes) - 1).bit_length())


def _tables(t: Task):
    rank_index = np.rint(t.rank * (t.n_actions - 1)).astype(np.int64)
    if not np.array_equal(t.rank, np.arange(t.n_actions)[rank_index] / (t.n_actions - 1)):
        raise ValueError("task ranks must lie on the grid k / (n_actions - 1)")
    return (jnp.asarray(t.cum_prob), jnp.asarray(t.next_state), jnp.asarray(t.reward),
            jnp.asarray(t.terminated), jnp.asarray(t.init_cum), jnp.asarray(rank_index))


def _keys(seeds: Sequence[int]) -> np.ndarray:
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
    step_seconds: float = 1.2,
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
            raise ValueError(f"a teacher for {teacher.n_actions} actions, the task has "
                             f"{t.n_actions}")
    pairs = list(zip(teachers, configs, strict=True))
    # one kernel per (delayed teacher, aware rule): runs of one kernel share a program
    kinds = [(tc is not None and tc.attributes.delay > 0.0, _aware(tc, c)) for tc, c in pairs]
    widths = {}  # per kernel: the longest credit kernel of its runs
    for (tc, c), k in zip(pairs, kinds, strict=True):
        n = _credit(tc, c, step_seconds).size
        widths[k] = max(widths.get(k, 1), n, int(width or 1))
    built = [_params(tc, c, widths[k], step_seconds, t.n_actions)[0] for (tc, c), k in
             zip(pairs, kinds, strict=True)]
    if t.limit >= 4095 and any(d for d, _ in kinds):
        raise ValueError("delayed teachers need an episode step limit below 4095")
    static = dict(n_states=t.n_states, n_actions=t.n_actions, limit=t.limit,
                  capacity=_capacity(episodes), step_seconds=float(step_seconds),
                  chunk=int(chunk))
    n_episodes = jnp.asarray(int(episodes), dtype=jnp.int64)
    out = np.zeros((n_runs, episodes, 3))
    q = np.zeros((n_runs, t.n_states * t.n_actions))
    h = np.zeros_like(q)
    devices = jax.devices("cpu")
    n_dev = len(devices)
    mesh = jax.sharding.Mesh(np.array(devices), ("runs",))
    tables = _tables(t)
    pending = []
    # Rounds of `group` runs per device: one program for all devices, dispatched at once
    # (JAX runs them asynchronously, each device through its own queue of shards).
    for k_delayed, k_aware in [(d, a) for d in (True, False) for a in (False, True)]:
        idx = [r for r in range(n_runs) if kinds[r] == (k_delayed, k_aware)]
        if not idx:
            continue
        kind = dict(static, delayed=k_delayed, aware=k_aware,
                    width=widths[k_delayed, k_aware])
        fn = _sharded(mesh, tuple(sorted(kind.items())))
        per_dev = [idx[d::n_dev] for d in range(n_dev)]  # interleaved, for balance
        for k in range(-(-max(map(len, per_dev)) // group)):
            slots, padded = [], []
            for d in range(n_dev):
                mine = per_dev[d][k * group:(k + 1) * group]
                slots += [(d * group + j, r) for j, r in enumerate(mine)]
                padded += mine + [(mine or idx)[-1]] * (group - len(mine))  # pad: repeat
            params = _stack([built[r] for r in padded])
            keys = _keys([seeds[r] for r in padded])
            pending.append((slots, fn(tables, params, keys, n_episodes)))
    for slots, result in pending:
        result = [np.asarray(x) for x in jax.block_until_ready(result)]
        at, members = [j for j, _ in slots], [r for _, r in slots]
        out[members] = result[0][at, :episodes]
        q[members], h[members] = result[1][at], result[2][at]
        if callback is not None:
            callback(members, _runs(out[members], q[members], h[members], t))
    return _runs(out, q, h, t)


def _runs(out, q, h, t: Task) -> Runs:
    shape = (len(out), t.n_states, t.n_actions)
    return Runs(out[..., 0], out[..., 1].astype(np.int64), out[..., 2].astype(np.int64),
                q.reshape(shape), h.reshape(shape))


def replay(
    t: Task,
    teacher: SimulatedTeacher | None,
    noise: StepNoise,
    episodes: int,
    config: QTamerConfig | None = None,
    *,
    step_seconds: float = 1.2,
):
    """Run one Q-TAMER run on the given random numbers, step by step (for tests).

    Exactly ``len(noise.agent)`` steps are taken (feed the reference's numbers, see
    :class:`StepNoise`). Returns ``(Runs of one run, trace)`` with ``trace`` a tuple of
    per-step arrays ``(state, action, reward, sign, arrivals)``.
    """
    runtime.ensure_configured()
    config = QTamerConfig() if config is None else config
    width = _credit(teacher, config, step_seconds).size
    params, delayed = _params(teacher, config, width, step_seconds, t.n_actions)
    params = jax.tree.map(jnp.asarray, params)
    tables = _tables(t)
    aware = _aware(teacher, config)
    static = dict(n_states=t.n_states, n_actions=t.n_actions, limit=t.limit, width=width,
                  delayed=delayed, capacity=int(episodes), aware=aware)
    xs = (jnp.asarray(noise.agent).T, jnp.asarray(noise.env).T,
          feedback.Noise(*(jnp.asarray(x) for x in noise.teacher)))

    @jax.jit  # the tables and parameters are arguments: constants would be folded
    def run(tables, params, initial, xs):
        s0 = loop.first_above(tables[4], initial)
        carry = loop.initial_carry(tables, params, s0, **static)
        step = loop.make_step(tables, params, trace=True, n_actions=t.n_actions,
                              limit=t.limit, width=width, delayed=delayed,
                              episodes=int(episodes), aware=aware)
        agent, env, teacher = xs
        signs = loop.responded_signs(teacher, params, t.n_actions)
        xs = loop.prepare(tables, params, agent, env, signs, teacher.delay_z,
                            n_actions=t.n_actions, limit=t.limit,
                            step_seconds=float(step_seconds), delayed=delayed)
        return lax.scan(step, carry, xs)

    carry, trace = run(tables, params, jnp.asarray(noise.initial), xs)
    out = np.asarray(carry["out"])[None, :episodes]
    shape = (1, t.n_states, t.n_actions)
    runs = Runs(out[..., 0], out[..., 1].astype(np.int64), out[..., 2].astype(np.int64),
                np.asarray(carry["q"]).reshape(shape), np.asarray(carry["h"]).reshape(shape))
    return runs, tuple(np.asarray(x) for x in trace)
