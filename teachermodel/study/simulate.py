"""Synthetic studies like the paper's user study (§5), for tests, demos and recovery checks.

A simulated study has the shape of the real one (§5.1–5.2): a robot arm on
``teachermodel/CatchSphero-v0`` repeats trajectories recorded from a partly trained tabular
Q-learner, and each simulated participant watches ``trials`` of them and presses +1/−1.

Design
    The robot (`teachermodel.study.robot`): a partly trained Q-learner whose ``trajectories``
    epsilon-greedy episodes are recorded.  Each participant sees ``trials`` sessions; trial ``k``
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
    Population,
    build_truth,
    draw_self_reports,
    draw_truth,
    format_population,
    load_population,
)
from teachermodel.study.robot import TIME_DECIMALS, actions_table, robot, seed_sequence

__all__ = ["SimulatedStudy", "bundled_study_path", "create_study", "simulate_study", "write_study"]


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
    robot_seq, order_seq, trait_seq, press_seq, report_seq = seed_sequence(seed).spawn(5)
    ids = _participant_ids(n_participants)
    truth = (
        draw_truth(population.attributes, trait_seq, ids)
        if attributes is None
        else build_truth(attributes, ids)
    )
    trajectories, q = robot(design, robot_seq.entropy, tuple(robot_seq.spawn_key))
    orders = [
        np.random.default_rng(s).permutation(np.resize(np.arange(len(trajectories)), design.trials))
        for s in order_seq.spawn(len(ids))
    ]
    actions = actions_table(ids, orders, trajectories, design)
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
                    "t": np.round(np.asarray(presses.time)[valid].astype(float), TIME_DECIMALS),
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


def _toml_value(value) -> str:
    """A TOML literal of a str, int, finite float or list of them (JSON spells them alike)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False)
