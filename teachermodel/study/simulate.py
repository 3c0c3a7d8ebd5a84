"""Synthetic studies like the paper's user study (§5), for tests, demos and recovery checks.

A simulated study has the shape of the real one (§5.1–5.2): a robot arm on
``teachermodel/CatchSphero-v0`` repeats trajectories recorded from a partly trained tabular
Q-learner, and each simulated participant watches ``trials`` of them and presses +1/−1.

Design
    The robot: a `teachermodel.envs.qlearning.QLearner` trained for a few episodes (so it is neither
    random nor optimal), then ``trajectories`` epsilon-greedy episodes of it are recorded
    (episodes shorter than ``min_steps`` actions are skipped, as an experimenter would skip a
    Sphero placed under the cup).  Each participant sees ``trials`` sessions; trial ``k``
    replays one of the recorded trajectories, every trajectory equally often, in a random
    order.  Each action lasts ``action_duration`` seconds (the catch ``catch_duration``),
    followed by a pause of ``gap`` seconds, so ``t_i + d_i < t_{i+1}``; a session's clock
    starts at 0 at its first action.  ``rank``/``optimal`` come from
    `teachermodel.envs.q_star` through `teachermodel.envs.annotate`.
Teachers
    Each participant's true attributes (F, D, S, B, A), κ and σ_δ are drawn from the
    population (`teachermodel.study.population.draw_truth`) or given explicitly.  Presses come from
    `teachermodel.feedback.sample_presses`, the one §4b process, with the participant's true
    values (and the design's ``stray_rate``); self-reports from the self-perception model
    (`teachermodel.study.population.draw_self_reports`).  Action and press times are rounded to
    the microsecond, as a log would record them.

Randomness
    One integer seed; `numpy.random.SeedSequence` spawns independent streams for the robot,
    the trial orders, the attributes, the presses (a JAX key) and the self-reports, and the
    last four per participant: the first n participants of a larger study equal a study of
    n, and replacing the population by explicit ``attributes`` leaves the robot, the trial
    orders and the press noise unchanged.

The population and design live in a versioned TOML file (`teachermodel.study.population`, default
`teachermodel.study.population.POPULATION_FILE`).  `simulate_study` is pure
(tables in, nothing written); `write_study` writes the study directory atomically with
`teachermodel.study.logs.write`, plus ``truth.csv`` (the true attributes) and ``simulation.toml``
(seed, participants, the population used), which `teachermodel.study.logs.load` ignores.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.outputs import atomic_directory, write_table
from teachermodel.study.population import (
    POPULATION_FILE,
    Design,
    Population,
    build_truth,
    draw_self_reports,
    draw_truth,
    format_population,
    load_population,
)

__all__ = [
    "SimulatedStudy",
    "bundled_study_path",
    "record_trajectories",
    "create_study",
    "simulate_study",
    "write_study",
]

_TIME_DECIMALS = 6  # action and press times are logged to the microsecond


# ---- simulation -------------------------------------------------------------------------


class SimulatedStudy(NamedTuple):
    """The tables of a simulated study, plus the true parameters.

    actions, presses, self_reports: as `teachermodel.study.logs.load` returns them (sorted, default
    index); truth: one row per participant, columns `teachermodel.study.population.TRUTH_COLUMNS`.
    """

    actions: pd.DataFrame
    presses: pd.DataFrame
    self_reports: pd.DataFrame
    truth: pd.DataFrame


def record_trajectories(design: Design, seed) -> list[pd.DataFrame]:
    """The robot's recorded trajectories: ``design.trajectories`` frames of ``state, action``.

    ``seed`` is an int or a `numpy.random.SeedSequence`.  A `QLearner` is trained for
    ``design.train_episodes`` episodes with `teachermodel.envs.qlearning.train_q_learning`, then
    epsilon-greedy episodes (``record_epsilon``; ties broken at random) are rolled out on the
    registered env (its time limit applies) and kept when they have at least ``min_steps``
    actions.
    """
    import gymnasium as gym

    import teachermodel.envs  # noqa: F401  (registers teachermodel/CatchSphero-v0)
    from teachermodel.envs.qlearning import train_q_learning

    train_seq, env_seq, agent_seq = _seq(seed).spawn(3)
    env = gym.make(design.env_id)
    try:
        q = train_q_learning(
            env,
            design.train_episodes,
            int(train_seq.generate_state(1)[0]),
            alpha=design.train_alpha,
            epsilon=design.train_epsilon,
        ).q
        rng = np.random.default_rng(agent_seq)
        n_actions = q.shape[1]
        kept: list[pd.DataFrame] = []
        env_seed: int | None = int(env_seq.generate_state(1)[0])
        for _ in range(1000 * design.trajectories):
            state, _ = env.reset(seed=env_seed)
            env_seed, done, rows = None, False, []
            while not done:
                if rng.random() < design.record_epsilon:
                    action = int(rng.integers(n_actions))
                else:
                    best = np.flatnonzero(q[state] == q[state].max())
                    action = int(best[rng.integers(best.size)])
                rows.append((state, action))
                state, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            if len(rows) >= design.min_steps:
                kept.append(pd.DataFrame(rows, columns=["state", "action"]))
                if len(kept) == design.trajectories:
                    return kept
    finally:
        env.close()
    raise RuntimeError(
        f"fewer than {design.trajectories} episodes of at least "
        f"{design.min_steps} steps in {1000 * design.trajectories} tries"
    )


def simulate_study(
    n_participants: int,
    seed: int,
    population: Population | str | os.PathLike | None = None,
    *,
    attributes: pd.DataFrame | None = None,
) -> SimulatedStudy:
    """Simulate a §5-like study of ``n_participants`` people (pure: nothing is written).

    Parameters
    ----------
    n_participants
        Number of simulated participants (ids ``P01``, ``P02``, …; sessions ``P01-T01``, …).
    seed
        The one seed (non-negative int) of everything random; same seed ⇒ identical tables.
    population
        A `Population`, the path of a population file, or None for `POPULATION_FILE`.
    attributes
        Explicit true parameters instead of population draws: one row per participant with
        columns ``frequency, delay, strictness, bias, accuracy, kappa, delay_shape`` (κ may be
        ``inf``; D = 0 presses exactly at the action's start).  The design, the robot, the
        trial orders and the press noise stay those of ``seed``.

    Returns
    -------
    SimulatedStudy
        ``(actions, presses, self_reports, truth)``.
    """
    import jax

    from teachermodel import feedback, runtime
    from teachermodel.envs import annotate

    runtime.ensure_configured()
    if int(n_participants) < 1:
        raise ValueError(f"n_participants must be >= 1, got {n_participants}")
    if not isinstance(population, Population):
        population = load_population(population)
    design = population.design
    robot_seq, order_seq, trait_seq, press_seq, report_seq = _seq(seed).spawn(5)
    ids = _participant_ids(n_participants)
    truth = (
        draw_truth(population.attributes, trait_seq, ids)
        if attributes is None
        else build_truth(attributes, ids)
    )
    trajectories, q = _robot(design, robot_seq.entropy, tuple(robot_seq.spawn_key))
    orders = [
        np.random.default_rng(s).permutation(np.resize(np.arange(len(trajectories)), design.trials))
        for s in order_seq.spawn(len(ids))
    ]
    actions = _actions(ids, orders, trajectories, design)
    actions = annotate(actions, q)

    n_actions = int(q.shape[1])
    width = max(len(t) for t in trajectories)
    key = jax.random.key(int(press_seq.generate_state(1)[0]))
    frames = []
    for p, who in enumerate(ids):
        mine = actions[actions["participant"] == who]
        grid = {c: np.zeros((design.trials, width)) for c in ("rank", "t_start", "duration")}
        mask = np.zeros((design.trials, width), dtype=bool)
        sessions = []
        for k, (session, rows) in enumerate(mine.groupby("session", sort=True)):
            sessions.append(session)
            n = len(rows)
            for c in grid:
                grid[c][k, :n] = rows[c].to_numpy(float)
            mask[k, :n] = True
        row = truth.iloc[p]
        presses = feedback.sample_presses(
            jax.random.fold_in(key, p),
            feedback.Attributes(*(float(row[a]) for a in ATTRIBUTES)),
            float(row["kappa"]),
            float(row["delay_shape"]),
            grid["rank"],
            grid["t_start"],
            n_actions,
            design.stray_rate,
            mask=mask,
            duration=grid["duration"],
        )
        valid = np.asarray(presses.mask)
        k_index = np.nonzero(valid)[0]
        frames.append(
            pd.DataFrame(
                {
                    "participant": who,
                    "session": np.asarray(sessions, dtype=object)[k_index],
                    "t": np.round(np.asarray(presses.time)[valid].astype(float), _TIME_DECIMALS),
                    "value": np.asarray(presses.value)[valid].astype(np.int64),
                }
            )
        )
    presses = pd.concat(frames, ignore_index=True)
    presses = presses.sort_values(["participant", "session", "t"], kind="stable", ignore_index=True)
    reports = draw_self_reports(truth, population.self_report, report_seq)
    return SimulatedStudy(actions, presses, reports, truth)


def write_study(
    out_dir,
    study: SimulatedStudy,
    *,
    seed: int,
    population: Population | str | os.PathLike | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a simulated study directory atomically; return its path.

    ``out_dir`` gets ``actions.csv``, ``presses.csv``, ``self_reports.csv`` and
    ``study.toml`` (through `teachermodel.study.logs.write`, which validates them), ``truth.csv``
    and ``simulation.toml`` (the ``seed``, the participant count and the ``population`` used,
    as given to `simulate_study`).  Everything is written into a hidden sibling directory
    that then replaces ``out_dir``.

    Raises
    ------
    StudyError
        ``out_dir`` exists and is not empty (and ``overwrite`` is False), or is a file.
    """
    from teachermodel import __version__
    from teachermodel.study import logs

    out = Path(out_dir)
    _check_out_dir(out, overwrite)
    if not isinstance(population, Population):
        source = POPULATION_FILE if population is None else Path(population)
        population = load_population(source)
        name = source.name
    else:
        name = "(in memory)"
    design = population.design
    config = logs.StudyConfig(
        env_id=design.env_id,
        n_actions=int(_n_actions(design.env_id)),
        action_duration=design.action_duration,
    )
    with atomic_directory(out) as stage:
        logs.write(stage, study.actions, study.presses, study.self_reports, config)
        write_table(study.truth, stage / "truth.csv")
        settings = population.model_dump(mode="json")
        digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()
        (stage / "simulation.toml").write_text(
            "# How this study was simulated (teachermodel.study.simulate); not read by logs.load.\n"
            f"seed = {int(seed)}\n"
            f"participants = {study.truth.shape[0]}\n"
            f"population_file = {_toml_value(name)}\n"
            f"population_sha256 = {_toml_value(digest)}\n"
            f"teachermodel_version = {_toml_value(__version__)}\n\n" + format_population(population)
        )
    return out


def create_study(
    out_dir,
    n_participants: int,
    seed: int,
    population: str | os.PathLike | None = None,
    *,
    overwrite: bool = False,
) -> Path:
    """`simulate_study` then `write_study` (what ``teachermodel simulate-study`` does).

    ``out_dir`` and the population file are checked before anything is simulated.

    Raises
    ------
    StudyError
        ``out_dir`` exists and is not empty (and ``overwrite`` is False) or is a file; the
        population file is missing or invalid.
    """
    _check_out_dir(Path(out_dir), overwrite)
    model = load_population(population)
    study = simulate_study(n_participants, seed, model)
    source = POPULATION_FILE if population is None else Path(population)
    return write_study(out_dir, study, seed=seed, population=source, overwrite=overwrite)


def bundled_study_path() -> Path:
    """The bundled simulated study (22 participants, seed 0): ``teachermodel/data/catch_study``."""
    return Path(str(resources.files("teachermodel").joinpath("data", "catch_study")))


# ---- helpers ----------------------------------------------------------------------------


def _check_out_dir(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise StudyError("exists and is not a directory", file=out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise StudyError(
            "directory exists and is not empty (pass --overwrite to replace it)", file=out
        )


@functools.lru_cache(maxsize=4)
def _robot(
    design: Design, entropy, spawn_key: tuple
) -> tuple[tuple[pd.DataFrame, ...], np.ndarray]:
    """The recorded trajectories and ``q_star`` (cached: both depend on the design and seed only;
    callers only read them)."""
    from teachermodel.envs import q_star

    seq = np.random.SeedSequence(entropy, spawn_key=spawn_key)
    q = q_star(design.env_id)
    q.flags.writeable = False
    return tuple(record_trajectories(design, seq)), q


def _seq(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def _n_actions(env_id: str) -> int:
    import gymnasium as gym

    import teachermodel.envs  # noqa: F401

    env = gym.make(env_id)
    try:
        return int(env.action_space.n)
    finally:
        env.close()


def _participant_ids(n: int) -> list[str]:
    width = max(2, len(str(n)))
    return [f"P{p + 1:0{width}d}" for p in range(n)]


def _actions(ids, orders, trajectories, design: Design) -> pd.DataFrame:
    from teachermodel.envs.catch_sphero import CATCH

    timing = []
    for traj in trajectories:
        duration = np.where(
            traj["action"].to_numpy() == CATCH, design.catch_duration, design.action_duration
        ).astype(float)
        t_start = np.round(
            np.concatenate([[0.0], np.cumsum(duration + design.gap)[:-1]]), _TIME_DECIMALS
        )
        timing.append(
            (traj["state"].to_numpy(np.int64), traj["action"].to_numpy(np.int64), t_start, duration)
        )
    width = max(2, len(str(design.trials)))
    columns = {
        c: [] for c in ("participant", "session", "step", "state", "action", "t_start", "duration")
    }
    for who, order in zip(ids, orders, strict=True):
        for k, j in enumerate(order):
            state, action, t_start, duration = timing[int(j)]
            n = len(state)
            columns["participant"].append(np.full(n, who, dtype=object))
            columns["session"].append(np.full(n, f"{who}-T{k + 1:0{width}d}", dtype=object))
            columns["step"].append(np.arange(n, dtype=np.int64))
            for name, values in zip(
                ("state", "action", "t_start", "duration"),
                (state, action, t_start, duration),
                strict=True,
            ):
                columns[name].append(values)
    frame = pd.DataFrame({name: np.concatenate(parts) for name, parts in columns.items()})
    return frame.astype({"participant": str, "session": str})


def _toml_value(value) -> str:
    """A TOML literal of a str, int, finite float or list of them (JSON spells them alike)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False)
