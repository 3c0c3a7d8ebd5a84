"""Synthetic studies like the paper's user study (§5), for tests, demos and recovery checks.

A simulated study has the shape of the real one (§5.1–5.2): a robot arm on
``teachermodel/CatchSphero-v0`` repeats trajectories recorded from a partly trained tabular
Q-learner, and each simulated participant watches ``trials`` of them and presses +1/−1.

Design
    The robot: a `teachermodel.agents.QLearner` trained for a few episodes (so it is neither
    random nor optimal), then ``trajectories`` epsilon-greedy episodes of it are recorded
    (episodes shorter than ``min_steps`` actions are skipped, as an experimenter would skip a
    Sphero placed under the cup).  Each participant sees ``trials`` sessions; trial ``k``
    replays one of the recorded trajectories, every trajectory equally often, in a random
    order.  Each action lasts ``action_duration`` seconds (the catch ``catch_duration``),
    followed by a pause of ``gap`` seconds, so ``t_i + d_i < t_{i+1}``; a session's clock
    starts at 0 at its first action.  ``rank``/``optimal`` come from
    `teachermodel.envs.q_star` through `teachermodel.envs.annotate`.
Teachers
    Each participant's true attributes (F, D, S, B, A), decision sharpness κ and delay shape
    σ_δ are independent draws from the population: per attribute a mixture of normals on the
    link scale (logit for F, S, B, A; log for D, κ, σ_δ), parameterised by the median in
    natural units.  Presses come from `teachermodel.feedback.sample_presses`, the one §4b
    process, with the participant's true values (and the design's ``stray_rate``).
Self-reports
    A self-perception model after §6.2.2, per participant with noise ε ~ N(0, 1):

    - frequency = clip(F + frequency_shift + frequency_sd·ε, 0, 1): the slider stops at "one
      press per action" (1), so people who skip a few actions still mostly report 1;
    - delay = clip(D·delay_shrink + delay_sd·ε, 0, delay_max): delays are under-reported,
      many at the slider's 0 end (≤ 0.01 s);
    - strictness = m + strictness_sd·ε, with the mode m = the high mode with probability
      clip(0.5 + strictness_coupling·(S − strictness_center), 0, 1), else the low one:
      bimodal (around 0.55 and 0.75), weakly related to the truth;
    - bias = B + bias_sd·ε: known fairly well;
    - accuracy = clip(A + accuracy_shift + accuracy_sd·ε, 0, 1): over-reported, many ≥ 0.99;

    every value clipped to its slider range ([0, 1], delay [0, delay_max] s) and rounded to
    the sliders' resolution, 0.001.  Action and press times are rounded to the microsecond,
    as a log would record them.

Randomness
    One integer seed; `numpy.random.SeedSequence` spawns independent streams for the robot,
    the trial orders, the attributes, the presses (a JAX key) and the self-reports, and the
    last four per participant: the first n participants of a larger study equal a study of
    n, and replacing the population by explicit ``attributes`` leaves the robot, the trial
    orders and the press noise unchanged.

The population and design live in a versioned TOML file (default
``models/population/study_v1.toml``, every value commented there).  `simulate_study` is pure
(tables in, nothing written); `write_study` writes the study directory atomically with
`teachermodel.logs.write`, plus ``truth.csv`` (the true attributes) and ``simulation.toml``
(seed, participants, the population used), which `teachermodel.logs.load` ignores.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import shutil
import tomllib
import uuid
from importlib import resources
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from teachermodel.errors import StudyError
from teachermodel.schema import ATTRIBUTES

__all__ = [
    "POPULATION_FILE",
    "TRUTH_COLUMNS",
    "Population",
    "SimulatedStudy",
    "bundled_study_path",
    "load_population",
    "record_trajectories",
    "run",
    "simulate_study",
    "write_study",
]

POPULATION_FILE = (
    Path(__file__).resolve().parent.parent / "models" / "population" / "study_v1.toml"
)
"""The default population and study design (the repository's model zoo, DESIGN §9)."""

TRUTH_COLUMNS = ("participant", *ATTRIBUTES, "kappa", "delay_shape")
"""Columns of ``truth.csv``: the true process parameters of each simulated participant."""

_PARAMETERS = (*ATTRIBUTES, "kappa", "delay_shape")
_TIME_DECIMALS = 6  # action and press times are logged to the microsecond
_REPORT_DECIMALS = 3  # the sliders' resolution
_LOGIT = {"frequency", "strictness", "bias", "accuracy"}


# ---- the population file ----------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Component(_Strict):
    """One normal component on the link scale: weight, median (natural units), link-scale sd."""

    weight: float = Field(default=1.0, gt=0.0, le=1.0)
    median: float = Field(allow_inf_nan=False)
    sd: float = Field(ge=0.0, allow_inf_nan=False)


class Design(_Strict):
    """The task, the robot and the timing (see the module docstring)."""

    env_id: str
    train_episodes: int = Field(ge=0)
    train_alpha: float = Field(gt=0.0, le=1.0)
    train_epsilon: float = Field(ge=0.0, le=1.0)
    record_epsilon: float = Field(ge=0.0, le=1.0)
    trajectories: int = Field(ge=1)
    min_steps: int = Field(ge=1)
    trials: int = Field(ge=1)
    action_duration: float = Field(gt=0.0, allow_inf_nan=False)
    catch_duration: float = Field(gt=0.0, allow_inf_nan=False)
    gap: float = Field(gt=0.0, allow_inf_nan=False)
    stray_rate: float = Field(ge=0.0, allow_inf_nan=False)


class Traits(_Strict):
    """The population: a mixture of link-scale normals per process parameter."""

    frequency: list[Component] = Field(min_length=1)
    delay: list[Component] = Field(min_length=1)
    strictness: list[Component] = Field(min_length=1)
    bias: list[Component] = Field(min_length=1)
    accuracy: list[Component] = Field(min_length=1)
    kappa: list[Component] = Field(min_length=1)
    delay_shape: list[Component] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self) -> Traits:
        for name in _PARAMETERS:
            parts = getattr(self, name)
            total = sum(c.weight for c in parts)
            if not math.isclose(total, 1.0, abs_tol=1e-9):
                raise ValueError(f"{name}: component weights sum to {total}, not 1")
            for c in parts:
                if name in _LOGIT:
                    ok = 0.0 < c.median < 1.0 or (c.median in (0.0, 1.0) and c.sd == 0.0)
                    where = "in (0, 1) (0 or 1 only with sd = 0: a point mass)"
                else:
                    ok, where = c.median > 0.0, "> 0"
                if not ok:
                    raise ValueError(f"{name}: median must be {where}, got {c.median}")
        return self


class SelfPerception(_Strict):
    """The self-perception model of the reports (see the module docstring)."""

    frequency_shift: float
    frequency_sd: float = Field(ge=0.0)
    delay_shrink: float = Field(ge=0.0)
    delay_sd: float = Field(ge=0.0)
    delay_max: float = Field(gt=0.0)
    strictness_modes: tuple[float, float]
    strictness_sd: float = Field(ge=0.0)
    strictness_coupling: float
    strictness_center: float = Field(ge=0.0, le=1.0)
    bias_sd: float = Field(ge=0.0)
    accuracy_shift: float
    accuracy_sd: float = Field(ge=0.0)


class Population(_Strict):
    """A population file (format version 1): ``[design]``, ``[attributes]``, ``[self_report]``.

    Unknown keys are errors (pydantic, ``extra="forbid"``).
    """

    version: Literal[1]
    description: str = Field(min_length=1)
    design: Design
    attributes: Traits
    self_report: SelfPerception


def load_population(path=None) -> Population:
    """Read a population file (default `POPULATION_FILE`).

    Raises
    ------
    StudyError
        The file is missing, not TOML, or not a valid population (names the key).
    """
    path = POPULATION_FILE if path is None else Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError("no such population file", file=path) from None
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"not valid TOML: {err}", file=path) from None
    try:
        return Population.model_validate(raw)
    except ValidationError as err:
        problems = "; ".join(
            f"{'.'.join(str(part) for part in e['loc']) or '(top level)'}: "
            + ("unknown key" if e["type"] == "extra_forbidden" else e["msg"])
            for e in err.errors()[:3])
        raise StudyError(f"invalid population: {problems}", file=path) from None


# ---- simulation -------------------------------------------------------------------------


class SimulatedStudy(NamedTuple):
    """The tables of a simulated study (DESIGN §3), plus the true parameters.

    actions, presses, self_reports: as `teachermodel.logs.load` returns them (sorted, default
    index); truth: one row per participant, columns `TRUTH_COLUMNS`.
    """

    actions: pd.DataFrame
    presses: pd.DataFrame
    self_reports: pd.DataFrame
    truth: pd.DataFrame


def record_trajectories(design: Design, seed) -> list[pd.DataFrame]:
    """The robot's recorded trajectories: ``design.trajectories`` frames of ``state, action``.

    ``seed`` is an int or a `numpy.random.SeedSequence`.  A `QLearner` is trained for
    ``design.train_episodes`` episodes with `teachermodel.agents.train_q_learning`, then
    epsilon-greedy episodes (``record_epsilon``; ties broken at random) are rolled out on the
    registered env (its time limit applies) and kept when they have at least ``min_steps``
    actions.
    """
    import gymnasium as gym

    import teachermodel.envs  # noqa: F401  (registers teachermodel/CatchSphero-v0)
    from teachermodel.agents import train_q_learning

    train_seq, env_seq, agent_seq = _seq(seed).spawn(3)
    env = gym.make(design.env_id)
    try:
        q = train_q_learning(env, design.train_episodes, int(train_seq.generate_state(1)[0]),
                             alpha=design.train_alpha, epsilon=design.train_epsilon).q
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
    raise RuntimeError(f"fewer than {design.trajectories} episodes of at least "
                       f"{design.min_steps} steps in {1000 * design.trajectories} tries")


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

    from teachermodel import feedback
    from teachermodel.envs import annotate

    if int(n_participants) < 1:
        raise ValueError(f"n_participants must be >= 1, got {n_participants}")
    if not isinstance(population, Population):
        population = load_population(population)
    design = population.design
    robot_seq, order_seq, trait_seq, press_seq, report_seq = _seq(seed).spawn(5)
    ids = _participant_ids(n_participants)
    truth = (_draw_truth(population.attributes, trait_seq, ids) if attributes is None
             else _explicit_truth(attributes, ids))
    trajectories, q = _robot(design, robot_seq.entropy, tuple(robot_seq.spawn_key))
    orders = [np.random.default_rng(s).permutation(
        np.resize(np.arange(len(trajectories)), design.trials)) for s in order_seq.spawn(len(ids))]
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
            float(row["kappa"]), float(row["delay_shape"]), grid["rank"], grid["t_start"],
            n_actions, design.stray_rate, mask=mask, duration=grid["duration"],
        )
        valid = np.asarray(presses.mask)
        k_index = np.nonzero(valid)[0]
        frames.append(pd.DataFrame({
            "participant": who,
            "session": np.asarray(sessions, dtype=object)[k_index],
            "t": np.round(np.asarray(presses.time)[valid].astype(float), _TIME_DECIMALS),
            "value": np.asarray(presses.value)[valid].astype(np.int64),
        }))
    presses = pd.concat(frames, ignore_index=True)
    presses = presses.sort_values(["participant", "session", "t"], kind="stable",
                                  ignore_index=True)
    reports = _self_reports(truth, population.self_report, report_seq)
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
    ``study.toml`` (through `teachermodel.logs.write`, which validates them), ``truth.csv``
    and ``simulation.toml`` (the ``seed``, the participant count and the ``population`` used,
    as given to `simulate_study`).  Everything is written into a hidden sibling directory
    that then replaces ``out_dir``.

    Raises
    ------
    StudyError
        ``out_dir`` exists and is not empty (and ``overwrite`` is False), or is a file.
    """
    from teachermodel import __version__, logs

    out = Path(out_dir)
    _check_out_dir(out, overwrite)
    if not isinstance(population, Population):
        source = POPULATION_FILE if population is None else Path(population)
        population = load_population(source)
        name = source.name
    else:
        name = "(in memory)"
    design = population.design
    config = logs.StudyConfig(env_id=design.env_id, n_actions=int(_n_actions(design.env_id)),
                              action_duration=design.action_duration)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.stage")
    try:
        logs.write(stage, study.actions, study.presses, study.self_reports, config)
        logs.write_table(study.truth, stage / "truth.csv")
        settings = population.model_dump(mode="json")
        digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()
        (stage / "simulation.toml").write_text(
            "# How this study was simulated (teachermodel.simulate); not read by logs.load.\n"
            f"seed = {int(seed)}\n"
            f"participants = {study.truth.shape[0]}\n"
            f"population_file = {_toml_value(name)}\n"
            f"population_sha256 = {_toml_value(digest)}\n"
            f"teachermodel_version = {_toml_value(__version__)}\n\n"
            + _toml_tables(settings)
        )
        if out.is_dir() and any(out.iterdir()):
            old = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.old")
            os.replace(out, old)
            os.replace(stage, out)
            shutil.rmtree(old)
        else:
            if out.is_dir():
                out.rmdir()
            os.replace(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out


def run(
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
        raise StudyError("directory exists and is not empty (pass --overwrite to replace it)",
                         file=out)


@functools.lru_cache(maxsize=4)
def _robot(design: Design, entropy, spawn_key: tuple) -> tuple[tuple[pd.DataFrame, ...],
                                                              np.ndarray]:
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


def _draw_truth(traits: Traits, seq: np.random.SeedSequence, ids: list[str]) -> pd.DataFrame:
    rows = []
    for who, s in zip(ids, seq.spawn(len(ids)), strict=True):
        g = np.random.default_rng(s)
        row = {"participant": who}
        for name in _PARAMETERS:
            parts = getattr(traits, name)
            u, z = g.random(), g.standard_normal()
            cum = np.cumsum([c.weight for c in parts])
            c = parts[min(int(np.searchsorted(cum, u * cum[-1], side="right")), len(parts) - 1)]
            if name in _LOGIT and c.median in (0.0, 1.0):
                row[name] = c.median  # a point mass at the boundary (sd = 0)
            elif name in _LOGIT:
                logit = math.log(c.median / (1.0 - c.median)) + c.sd * z
                row[name] = 0.5 + 0.5 * math.tanh(0.5 * logit)
            else:
                row[name] = math.exp(math.log(c.median) + c.sd * z)
        rows.append(row)
    return pd.DataFrame(rows, columns=list(TRUTH_COLUMNS))


def _explicit_truth(attributes: pd.DataFrame, ids: list[str]) -> pd.DataFrame:
    missing = [c for c in _PARAMETERS if c not in attributes.columns]
    if missing:
        raise ValueError(f"attributes lack columns {missing}")
    if len(attributes) != len(ids):
        raise ValueError(f"attributes has {len(attributes)} rows for {len(ids)} participants")
    table = attributes[list(_PARAMETERS)].astype(float).reset_index(drop=True)
    unit = table[[c for c in _PARAMETERS if c in _LOGIT]].to_numpy()
    finite = table.drop(columns="kappa").to_numpy()
    ok = ((unit >= 0) & (unit <= 1)).all() and np.isfinite(finite).all() \
        and (table["delay"] >= 0).all() and (table["delay_shape"] >= 0).all() \
        and (table["kappa"] > 0).all()  # NaN fails every comparison
    if not ok:
        raise ValueError("attributes outside their ranges: probabilities in [0, 1], delay and "
                         "delay_shape finite and >= 0, kappa > 0 (inf allowed)")
    table.insert(0, "participant", ids)
    return table


def _actions(ids, orders, trajectories, design: Design) -> pd.DataFrame:
    from teachermodel.envs.catch_sphero import CATCH

    timing = []
    for traj in trajectories:
        duration = np.where(traj["action"].to_numpy() == CATCH, design.catch_duration,
                            design.action_duration).astype(float)
        t_start = np.round(np.concatenate([[0.0], np.cumsum(duration + design.gap)[:-1]]),
                           _TIME_DECIMALS)
        timing.append((traj["state"].to_numpy(np.int64), traj["action"].to_numpy(np.int64),
                       t_start, duration))
    width = max(2, len(str(design.trials)))
    columns = {c: [] for c in ("participant", "session", "step", "state", "action", "t_start",
                               "duration")}
    for who, order in zip(ids, orders, strict=True):
        for k, j in enumerate(order):
            state, action, t_start, duration = timing[int(j)]
            n = len(state)
            columns["participant"].append(np.full(n, who, dtype=object))
            columns["session"].append(np.full(n, f"{who}-T{k + 1:0{width}d}", dtype=object))
            columns["step"].append(np.arange(n, dtype=np.int64))
            for name, values in zip(("state", "action", "t_start", "duration"),
                                    (state, action, t_start, duration), strict=True):
                columns[name].append(values)
    frame = pd.DataFrame({name: np.concatenate(parts) for name, parts in columns.items()})
    return frame.astype({"participant": str, "session": str})


def _self_reports(truth: pd.DataFrame, model: SelfPerception, seq) -> pd.DataFrame:
    rows = []
    for (_, t), s in zip(truth.iterrows(), seq.spawn(len(truth)), strict=True):
        g = np.random.default_rng(s)
        e = g.standard_normal(5)
        high = g.random() < np.clip(
            0.5 + model.strictness_coupling * (t["strictness"] - model.strictness_center), 0, 1)
        rows.append({
            "participant": t["participant"],
            "frequency": t["frequency"] + model.frequency_shift + model.frequency_sd * e[0],
            "delay": np.clip(t["delay"] * model.delay_shrink + model.delay_sd * e[1],
                             0.0, model.delay_max),
            "strictness": model.strictness_modes[int(high)] + model.strictness_sd * e[2],
            "bias": t["bias"] + model.bias_sd * e[3],
            "accuracy": t["accuracy"] + model.accuracy_shift + model.accuracy_sd * e[4],
        })
    reports = pd.DataFrame(rows, columns=["participant", *ATTRIBUTES])
    for name in ("frequency", "strictness", "bias", "accuracy"):
        reports[name] = reports[name].clip(0.0, 1.0)
    return reports.round({name: _REPORT_DECIMALS for name in ATTRIBUTES})


def _toml_tables(settings: dict, prefix: str = "population") -> str:
    """The population as TOML tables (no comments) under ``[population...]``."""
    scalars = {k: v for k, v in settings.items() if not isinstance(v, dict | list)
               or (isinstance(v, list) and not (v and isinstance(v[0], dict)))}
    lines = [f"[{prefix}]"] + [f"{k} = {_toml_value(v)}" for k, v in scalars.items()]
    text = "\n".join(lines) + "\n"
    for key, value in settings.items():
        if isinstance(value, dict):
            text += "\n" + _toml_tables(value, f"{prefix}.{key}")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                text += f"\n[[{prefix}.{key}]]\n" + "".join(
                    f"{k} = {_toml_value(v)}\n" for k, v in item.items())
    return text


def _toml_value(value) -> str:
    """A TOML literal of a str, int, finite float or list of them (JSON spells them alike)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False)
