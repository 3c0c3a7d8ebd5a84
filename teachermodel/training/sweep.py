"""Attribute sweeps: grids of teachers × seeds, resumable runs, tidy learning curves.

A :class:`Sweep` is a list of :class:`~teachermodel.training.conditions.Condition` (a teacher, a
teacher drawn from a posterior file for each run, or none) crossed with seeds, on one env,
with one :class:`~teachermodel.training.qtamer.QTamerConfig`;
:mod:`teachermodel.training.conditions` builds them (the paper's §4.3 grid is
:func:`~teachermodel.training.conditions.figure3`). :func:`train_conditions` trains every run (the
JAX engine by default), stores each finished run as its own chunk under ``OUT/runs/`` (so an
interrupted sweep resumes where it stopped) and assembles the tidy curves ``OUT/curves.parquet`` —
one row per run and episode, columns :data:`CURVE_COLUMNS` — written atomically at the end;
:mod:`teachermodel.training.curves` turns curves into the numbers the paper's claims are checked
with.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.errors import StudyError
from teachermodel.outputs import write_table, write_text
from teachermodel.training.conditions import Condition, PosteriorTeacher
from teachermodel.training.qtamer import QTamerConfig
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import STEP_SECONDS

__all__ = ["CURVE_COLUMNS", "Sweep", "env_id", "n_actions", "train_conditions"]

CURVE_COLUMNS = (
    "condition",
    "attribute",
    "value",
    "seed",
    "episode",
    "return",
    "steps",
    "presses",
    "teacher",
)
"""Columns of the sweep's tidy curves: ``attribute``/``value`` are null for the baseline
conditions (``"perfect"`` or ``"base"``, and ``"none"``); ``teacher`` is the name of the run's
teacher (for a posterior condition its draw, e.g. ``"P03@1.27"``; null without
a teacher)."""


def env_id(name: str | None) -> str:
    """``name`` checked against gymnasium's registry; ``None``: Taxi (:func:`envs.taxi_id`)."""
    import gymnasium as gym

    from teachermodel import envs

    if name is None:
        return envs.taxi_id()
    if name not in gym.registry:
        raise StudyError(f"unknown environment {name!r} (not registered with gymnasium)")
    return name


def n_actions(env_id: str) -> int:
    """The action count of a registered env with ``Discrete`` actions."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        if not isinstance(env.action_space, gym.spaces.Discrete):
            raise StudyError(f"{env_id} has no Discrete action space (tabular agents need one)")
        return int(env.action_space.n)
    finally:
        env.close()


@dataclass(frozen=True)
class Sweep:
    """Conditions × seeds on ``env_id`` for ``episodes`` episodes each."""

    env_id: str
    conditions: tuple[Condition, ...]
    seeds: tuple[int, ...]
    episodes: int
    config: QTamerConfig = QTamerConfig()
    step_seconds: float = STEP_SECONDS

    def __post_init__(self):
        object.__setattr__(self, "conditions", tuple(self.conditions))
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise ValueError("condition names must be unique")
        if self.episodes < 1 or not self.seeds or not self.conditions:
            raise ValueError("a sweep needs >= 1 episode, seed and condition")

    @property
    def runs(self) -> list[tuple[Condition, int]]:
        """Every (condition, seed), conditions outer."""
        return [(c, s) for c in self.conditions for s in self.seeds]

    @functools.cached_property
    def teachers(self) -> list[SimulatedTeacher | None]:
        """The teacher of each of :attr:`runs` (a posterior condition's draw for its seed)."""
        return [c.teacher_for(s) for c, s in self.runs]

    def describe(self) -> dict:
        """A JSON description: what makes two sweeps the same (checked on resume); a
        posterior condition lists the teacher drawn for each seed."""

        def who(t):
            if t is None:
                return None
            return {
                "name": t.name,
                "attributes": dict(t.attributes._asdict()),
                "kappa": repr(t.kappa),
                "delay_shape": t.delay_shape,
                "n_actions": t.n_actions,
            }

        drawn = dict(zip(((c.name, s) for c, s in self.runs), self.teachers, strict=True))

        def teacher(c):
            if not isinstance(c.teacher, PosteriorTeacher):
                return who(c.teacher)
            return {
                "posterior": c.teacher.describe(),
                "draws": {str(s): who(drawn[c.name, s]) for s in self.seeds},
            }

        return {
            "columns": list(CURVE_COLUMNS),
            "env_id": self.env_id,
            "episodes": self.episodes,
            "seeds": list(self.seeds),
            "config": dataclasses.asdict(self.config),
            "step_seconds": self.step_seconds,
            "conditions": [
                {"name": c.name, "attribute": c.attribute, "value": c.value, "teacher": teacher(c)}
                for c in self.conditions
            ],
        }


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]", "_", name)


def _chunk_path(runs_dir: Path, condition: Condition, seed: int, key: str) -> Path:
    return runs_dir / f"{_slug(condition.name)}__seed{seed}__{key}.parquet"


def _read_chunk(path: Path, condition: Condition, seed: int, episodes: int) -> pd.DataFrame:
    """A stored run, checked to be the finished run ``(condition, seed)`` of ``episodes``
    episodes (a file copied from another run or cut short is a `StudyError`)."""
    try:
        frame = pd.read_parquet(path)
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise StudyError(
            f"not a readable run of this sweep ({type(err).__name__}); delete "
            "it to train the run again",
            file=path,
        ) from None
    problem = None
    if tuple(frame.columns) != CURVE_COLUMNS:
        problem = f"columns {', '.join(map(str, frame.columns))}"
    elif len(frame) != episodes or not (frame["episode"].to_numpy() == np.arange(episodes)).all():
        problem = f"{len(frame)} episodes, not {episodes}"
    elif not ((frame["condition"] == condition.name).all() and (frame["seed"] == seed).all()):
        problem = "rows of another condition or seed"
    if problem is not None:
        raise StudyError(
            f"not the run ({condition.name!r}, seed {seed}) of this sweep: "
            f"{problem}; delete it to train the run again",
            file=path,
        )
    return frame


def _frame(condition: Condition, seed: int, teacher, returns, steps, presses) -> pd.DataFrame:
    n = len(returns)
    return pd.DataFrame(
        {
            "condition": pd.Series([condition.name] * n, dtype="string"),
            "attribute": pd.Series([condition.attribute] * n, dtype="string"),
            "value": np.full(n, np.nan if condition.value is None else condition.value),
            "seed": np.full(n, seed, dtype=np.int64),
            "episode": np.arange(n, dtype=np.int64),
            "return": np.asarray(returns, dtype=float),
            "steps": np.asarray(steps, dtype=np.int64),
            "presses": np.asarray(presses, dtype=np.int64),
            "teacher": pd.Series([None if teacher is None else teacher.name] * n, dtype="string"),
        }
    )


def train_conditions(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    resume: bool = False,
    engine: str = "jax",
    progress: bool = True,
    on_run: Callable[[Condition, int], None] | None = None,
) -> Path:
    """Train every run of ``sweep`` and write ``out_dir/curves.parquet``; return its path.

    Each finished run is stored atomically as ``out_dir/runs/<condition>__seed<k>__<key>
    .parquet`` (``key``: a hash of the sweep's :meth:`Sweep.describe`, also written to
    ``out_dir/sweep.json``). With ``resume`` the runs whose chunk exists are skipped;
    without it every run is trained again. Both engines train each run with its teacher of
    :attr:`Sweep.teachers`. The curves
    file is assembled from the chunks at the end and replaces any old one atomically, so it
    is always complete. ``engine``: ``"jax"`` (:mod:`teachermodel.training.engine`) or
    ``"reference"`` (:func:`teachermodel.training.reference.train`, slow). ``progress`` shows a
    progress bar (rich) on stderr; ``on_run(condition, seed)`` is called after each stored
    run.
    """
    if engine not in ("jax", "reference"):
        raise StudyError(f"engine must be 'jax' or 'reference', got {engine!r}")
    out = Path(out_dir)
    runs_dir = out / "runs"
    for path in (out, runs_dir):
        if path.exists() and not path.is_dir():
            raise StudyError("exists and is not a directory", file=path)
    from teachermodel.training.engine import STREAM

    description = {**sweep.describe(), "stream": STREAM if engine == "jax" else engine}
    text = json.dumps(description, indent=1, sort_keys=True)
    key = hashlib.sha256(text.encode()).hexdigest()[:12]
    all_runs = sweep.runs
    paths = [_chunk_path(runs_dir, c, s, key) for c, s in all_runs]
    todo = [i for i, p in enumerate(paths) if not (resume and p.exists())]
    finished = {
        i: _read_chunk(paths[i], *all_runs[i], sweep.episodes)
        for i in range(len(paths))
        if i not in todo
    }
    # the task is checked before anything is written: bad input leaves OUT as it was
    task = _task(sweep.env_id, engine) if todo else None
    runs_dir.mkdir(parents=True, exist_ok=True)
    write_text(out / "sweep.json", text)

    def store(i: int, returns, steps, presses) -> None:
        condition, seed = all_runs[i]
        write_table(_frame(condition, seed, sweep.teachers[i], returns, steps, presses), paths[i])
        if on_run is not None:
            on_run(condition, seed)

    with _progress(progress, len(todo), f"{sweep.env_id}: {len(todo)} runs") as advance:
        if todo and engine == "jax":
            _run_jax(sweep, task, todo, store, advance)
        elif todo:
            _run_reference(sweep, todo, store, advance)
    frames = [finished[i] if i in finished else pd.read_parquet(p) for i, p in enumerate(paths)]
    curves = pd.concat(frames, ignore_index=True)[list(CURVE_COLUMNS)]
    return write_table(curves, out / "curves.parquet")


def _task(env_id: str, engine: str):
    """The engine's task of ``env_id`` (or ``None`` for the reference loop), checked: a
    tabular env with Discrete spaces (and, for JAX, a step limit)."""
    from teachermodel import envs
    from teachermodel.training import engine as jax_engine

    try:
        if engine == "jax":
            return jax_engine.task(env_id)
        envs.transition_table(env_id)  # the teacher ranks actions by value iteration on P
        return None
    except (TypeError, ValueError) as err:
        raise StudyError(f"{env_id} cannot be trained on: {err}") from err


def _run_jax(sweep: Sweep, task, todo: list[int], store, advance) -> None:
    from teachermodel.training import engine

    all_runs = sweep.runs

    def done(members, runs):
        for j, member in enumerate(members):
            store(todo[member], runs.returns[j], runs.steps[j], runs.presses[j])
        advance(len(members))

    engine.train(
        task,
        [sweep.teachers[i] for i in todo],
        [all_runs[i][1] for i in todo],
        sweep.episodes,
        sweep.config,
        step_seconds=sweep.step_seconds,
        callback=done,
    )


def _run_reference(sweep: Sweep, todo: list[int], store, advance) -> None:
    from teachermodel import envs
    from teachermodel.training import reference

    all_runs = sweep.runs
    q = envs.q_star(sweep.env_id)
    for i in todo:
        result = reference.train(
            sweep.env_id,
            sweep.teachers[i],
            sweep.episodes,
            all_runs[i][1],
            sweep.config,
            q=q,
            step_seconds=sweep.step_seconds,
        )
        store(i, result.returns, result.steps, result.presses)
        advance(1)


class _progress:
    """A rich progress bar on stderr (or nothing); the context value advances it."""

    def __init__(self, show: bool, total: int, label: str):
        self.show, self.total, self.label = show, total, label

    def __enter__(self):
        if not self.show:
            return lambda n: None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self.bar = Progress(
            "{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=Console(stderr=True),
        )
        self.bar.__enter__()
        task = self.bar.add_task(self.label, total=self.total)
        return lambda n: self.bar.advance(task, n)

    def __exit__(self, *exc):
        if self.show:
            self.bar.__exit__(*exc)
        return False
