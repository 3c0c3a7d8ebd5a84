"""Robustness of Q-TAMER against a fitted population: many new teachers, one run each.

A :class:`Plan` says what to train: ``teachers`` people drawn from a posterior file
(:func:`draw_teachers`: new people from the population, or with ``participants`` the fitted
participants in turn, each at a random posterior draw), one Q-TAMER run per teacher and
combination rule on one env for ``episodes`` episodes, plus the *baselines*, the perfect
teacher and no teacher, on the first ``baselines`` run seeds (the teacher-aware rule
``"aware"`` believes in each run's own teacher, the population's mean teacher or the perfect
teacher: ``belief`` ``"teacher"``, ``"mean"`` or ``"oracle"``). :func:`train_population` trains
them in batches of ``batch`` teachers (each batch one call of
`teachermodel.training.batches.train_batch`, the JAX engine), stores each finished batch under
``OUT/runs/`` (so ``resume`` skips it), and returns the tidy tables (:class:`Outcome`, with the
columns of `teachermodel.training.batches`); `teachermodel.plots.report.write` writes them with
``report.md`` and the figures. With ``ray`` the batches are Ray tasks
(:mod:`teachermodel.training.cluster`); a run's result depends only on its teacher, rule and
seed, so both give the same tables.

Words: a *baseline* is a run without a varied teacher (the perfect teacher, no teacher), the
line the teachers are compared with; *reference* is kept for the reference loop
(:mod:`teachermodel.training.reference`).  The command line's ``--references`` and the file
``references.parquet`` keep their old name.

Failure (:func:`teachermodel.training.outcomes.failure_level`): a run *fails* when its final return
(the mean of the last ``window`` episodes) is below the no-teacher baseline's mean final
return less twice its standard deviation over the baseline seeds, i.e. when the teacher left
the agent clearly worse off than learning alone.  ``episodes_to_level`` is the first episode
whose ``window``-episode average reaches that same level (NaN: never).

Randomness: teacher ``i`` is drawn from ``numpy.random.default_rng([seed, i // 1024])``
(blocks of 1024 teachers, so the first teachers are the same whatever ``teachers`` is); its
run seed is ``SeedSequence([seed, i, 1])``'s first 32-bit word (:func:`run_seeds`), the same
for every rule (common random numbers across rules and with the baselines).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from teachermodel.errors import StudyError
from teachermodel.outputs import write_table, write_text
from teachermodel.training import outcomes
from teachermodel.training.batches import (
    BASELINE_COLUMNS,
    OUTCOME_COLUMNS,
    POPULATION_CURVE_COLUMNS,
    Batch,
    train_batch,
)
from teachermodel.training.progress import TrainingProgress
from teachermodel.training.teacher import SimulatedTeacher, posterior_teachers
from teachermodel.training.wrappers import STEP_SECONDS

__all__ = ["BLOCK", "Outcome", "Plan", "draw_teachers", "run_seeds", "train_population"]

BLOCK = 1024
"""Teachers drawn per generator (see the module docstring)."""


@dataclass(frozen=True)
class Plan:
    """What :func:`train_population` trains (see the module docstring); ``window`` defaults to
    ``min(100, max(1, episodes // 8))``; ``baselines``: the seeds of each baseline (the
    command line's ``--references``; :attr:`references` is its old name)."""

    env_id: str
    teachers: int
    episodes: int
    rules: tuple[str, ...] = ("shaping",)
    seed: int = 0
    participants: bool = False
    batch: int = 256
    baselines: int = 10
    curves: int = 20
    window: int | None = None
    step_seconds: float = STEP_SECONDS
    belief: str = "teacher"  # aware's: "teacher", "mean" (`aware.population_mean`), "oracle"

    def __post_init__(self):
        from teachermodel.training.qtamer import RULES

        object.__setattr__(self, "rules", tuple(self.rules))
        if self.window is None:
            object.__setattr__(self, "window", min(100, max(1, self.episodes // 8)))
        bad = [r for r in self.rules if r not in RULES]
        if bad or not self.rules or len(set(self.rules)) != len(self.rules):
            raise StudyError(
                f"--rule takes distinct names of {', '.join(RULES)}, got {','.join(self.rules)!r}"
            )
        if self.belief not in ("teacher", "mean", "oracle"):
            raise StudyError(f"--belief takes teacher, mean or oracle, got {self.belief!r}")
        for name in ("teachers", "episodes", "batch", "baselines", "window"):
            if getattr(self, name) < 1:
                flag = "references" if name == "baselines" else name  # the CLI's word
                raise StudyError(f"--{flag} must be at least 1, got {getattr(self, name)}")
        if self.seed < 0 or self.curves < 0:
            raise StudyError("--seed and --curves must not be negative")

    @property
    def references(self) -> int:
        """The old name of :attr:`baselines` (deprecated)."""
        return self.baselines

    def describe(self, tree) -> dict:
        """A JSON description: what makes two runs the same (checked on resume)."""
        fit = {k: str(tree.attrs[k]) for k in ("data_sha256", "created_at", "seed", "config")}
        return {
            "plan": dataclasses.asdict(self),
            "posterior": fit,
            "columns": [list(OUTCOME_COLUMNS), list(POPULATION_CURVE_COLUMNS)],
        }


def run_seeds(seed: int, start: int, stop: int) -> np.ndarray:
    """The run seeds of teachers ``start … stop - 1`` (int64, below 2³²)."""
    return np.asarray(
        [np.random.SeedSequence([seed, i, 1]).generate_state(1)[0] for i in range(start, stop)],
        dtype=np.int64,
    )


def draw_teachers(
    tree, n: int, seed: int, *, participants: bool = False, n_actions: int | None = None
) -> list[SimulatedTeacher]:
    """``n`` teachers from a posterior file's `xarray.DataTree`, each its own draw.

    Parameters
    ----------
    tree
        The posterior (`teachermodel.model.posterior.load`).
    n, seed
        How many, and the seed (see the module docstring for how it is used).
    participants
        ``False``: new people from the population (`teachermodel.analysis.summary.new_participant`,
        the fit's correlations included).  ``True``: the fitted participants in turn
        (teacher ``i`` is participant ``i mod P``) at a random posterior draw.
    n_actions
        The task's action count (default the fitted study's).
    """
    from teachermodel.analysis import summary

    post = tree["posterior"]
    total = int(post.sizes["chain"]) * int(post.sizes["draw"])
    n_actions = summary.n_actions(tree) if n_actions is None else int(n_actions)
    ids = [str(p) for p in post["participant"].values]
    out: list[SimulatedTeacher] = []
    for block in range(-(-n // BLOCK)):
        rng = np.random.default_rng([seed, block])
        flat = rng.integers(total, size=BLOCK)
        who = (
            [ids[i % len(ids)] for i in range(block * BLOCK, (block + 1) * BLOCK)]
            if participants
            else None
        )
        out += posterior_teachers(tree, flat, rng, who, n_actions=n_actions)
    return out[:n]


class Outcome(NamedTuple):
    """What :func:`train_population` trained: one row per teacher and rule
    (`OUTCOME_COLUMNS`), per baseline run (`BASELINE_COLUMNS`), the kept curves
    (`POPULATION_CURVE_COLUMNS`) and the failure level
    (`teachermodel.training.outcomes.failure_level`).
    `teachermodel.plots.report.write` turns it into tables, figures and ``report.md``."""

    teachers: pd.DataFrame
    baselines: pd.DataFrame
    curves: pd.DataFrame
    level: float


def train_population(
    tree,
    plan: Plan,
    out_dir,
    *,
    resume: bool = False,
    ray: str | None = None,
    progress: bool = True,
    cache_dir=None,
    batch_fn=None,
) -> Outcome:
    """Train ``plan`` with teachers of ``tree``, each finished batch stored under ``out_dir``.

    Parameters
    ----------
    tree
        The posterior file (`teachermodel.model.posterior.load`).
    plan
        What to train.
    out_dir
        Folder of the run (created): ``robustness.json`` (the plan) and ``runs/``, the
        finished batches.
    resume
        Skip the batches already stored for this plan and posterior.
    ray
        ``None``: train here; ``"local"``, ``"auto"`` or an address: batches as Ray tasks
        (`teachermodel.training.cluster.connect`).
    progress
        A progress bar on stderr (runs done, agent-steps/s, time left).
    cache_dir
        JAX compilation cache of Ray workers (`teachermodel.runtime`); ``None``: none.
    batch_fn
        Replaces `teachermodel.training.batches.train_batch` (same signature; for tests of
        lost workers).

    Returns
    -------
    Outcome
        The tables and the failure level.  Bad input raises `StudyError` before anything is
        written.
    """
    from teachermodel.training import engine, sweep

    out = Path(out_dir)
    for path in (out, out / "runs"):
        if path.exists() and not path.is_dir():
            raise StudyError("exists and is not a directory", file=path)
    text = json.dumps({**plan.describe(tree), "stream": engine.STREAM}, indent=1, sort_keys=True)
    n_actions = sweep.n_actions(plan.env_id)
    try:
        task = engine.task(plan.env_id)
    except (TypeError, ValueError) as err:
        raise StudyError(f"{plan.env_id} cannot be trained on: {err}") from err
    teachers = draw_teachers(
        tree, plan.teachers, plan.seed, participants=plan.participants, n_actions=n_actions
    )
    seeds = [int(s) for s in run_seeds(plan.seed, 0, plan.teachers)]
    batches = _Batches(
        runs=out / "runs",
        key=hashlib.sha256(text.encode()).hexdigest()[:12],
        resume=resume,
        task=task,
        fn=train_batch if batch_fn is None else batch_fn,
        ray=ray,
        progress=progress,
        cache_dir=cache_dir,
    )
    with contextlib.ExitStack() as stack:
        if ray is not None:  # connected before anything is written: a bad address writes nothing
            from teachermodel.training import cluster

            stack.enter_context(cluster.connect(ray))
        belief = plan.belief
        if belief == "mean":  # the mean of the first BLOCK people of the plan's seed
            from teachermodel.training.aware import population_mean

            belief = population_mean(draw_teachers(tree, BLOCK, plan.seed, n_actions=n_actions))
        batches.runs.mkdir(parents=True, exist_ok=True)
        write_text(out / "robustness.json", text)
        return _train(plan, batches, teachers, seeds, belief, SimulatedTeacher.perfect(n_actions))


def _train(plan: Plan, batches: _Batches, teachers, seeds, belief, perfect) -> Outcome:
    """The baselines first (their no-teacher runs set the failure level of every batch), then
    the teachers' batches."""
    base_seeds = tuple(int(s) for s in run_seeds(plan.seed, 0, plan.baselines))
    bases = [("none", plan.rules[0], None)] + [("perfect", r, perfect) for r in plan.rules]
    jobs = {
        f"baseline_{c}_{r}": Batch(
            plan, r, 0, (t,) * len(base_seeds), base_seeds, np.nan, condition=c, belief=belief
        )
        for c, r, t in bases
    }
    done = batches.execute(jobs, "baselines")
    baselines = pd.concat([done[k][0] for k in jobs], ignore_index=True)
    level = outcomes.failure_level(baselines)
    baselines = outcomes.with_level(baselines, done, jobs, level, plan.window)
    teacher_jobs = {}
    for rule in plan.rules:
        for start in range(0, plan.teachers, plan.batch):
            stop = min(start + plan.batch, plan.teachers)
            teacher_jobs[f"{rule}__batch{start // plan.batch:05d}"] = Batch(
                plan,
                rule,
                start,
                tuple(teachers[start:stop]),
                tuple(seeds[start:stop]),
                level,
                belief=belief,
            )
    done |= batches.execute(
        teacher_jobs, f"{plan.env_id}: {plan.teachers} teachers × {len(plan.rules)} rules"
    )
    table = pd.concat([done[k][0] for k in teacher_jobs], ignore_index=True)
    curves = pd.concat([done[k][1] for k in [*jobs, *teacher_jobs]], ignore_index=True)
    return Outcome(
        table[list(OUTCOME_COLUMNS)],
        baselines[list(BASELINE_COLUMNS)],
        curves[list(POPULATION_CURVE_COLUMNS)],
        level,
    )


@dataclass(frozen=True, kw_only=True)
class _Batches:
    """Where the batches of one :func:`train_population` are stored (``runs``, each file
    named with the plan's ``key``; ``resume`` reads them back) and how they train (``fn`` on
    ``task``, here or on Ray)."""

    runs: Path
    key: str
    resume: bool
    task: object
    fn: Callable
    ray: str | None
    progress: bool
    cache_dir: object

    def path(self, name: str) -> Path:
        return self.runs / f"{name}__{self.key}.parquet"

    def stored(self, name: str):
        """Batch ``name``'s stored ``(outcomes, curves)`` (``None``: not stored or no resume)."""
        if not (self.resume and self.path(name).exists()):
            return None
        try:
            return (pd.read_parquet(self.path(name)), pd.read_parquet(self.path(name + "_curves")))
        except (OSError, ValueError) as err:
            raise StudyError(
                f"not a readable batch ({type(err).__name__}); delete it to train it again",
                file=self.path(name),
            ) from None

    def store(self, name: str, result) -> None:
        write_table(result[1], self.path(name + "_curves"))
        write_table(result[0], self.path(name))  # last: its presence marks the batch done

    def execute(self, jobs: dict, label: str) -> dict:
        """Run the ``jobs`` not already stored, here or on Ray; return every job's result."""
        done = {name: r for name in jobs if (r := self.stored(name)) is not None}
        todo = {name: job for name, job in jobs.items() if name not in done}
        runs = sum(len(j.seeds) for j in todo.values())
        with TrainingProgress(self.progress, runs, label) as bar:
            if self.ray is None:
                results = ((name, self.fn(self.task, job)) for name, job in todo.items())
            elif todo:  # inside `cluster.connect` (see `train_population`)
                from teachermodel.training import cluster

                results = cluster.map_batches(self.fn, self.task, todo, cache_dir=self.cache_dir)
            else:
                results = ()
            for name, result in results:
                self.store(name, result)
                done[name] = result
                bar.advance(len(todo[name].seeds), result[2])
        return done
