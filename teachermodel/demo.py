"""The whole pipeline on the bundled study (``teachermodel demo``, ``make demo``).

A thin sequence of library calls, nothing else; every step is what a user would type:

1. load the bundled 22-participant catching study (`teachermodel.study.simulate.bundled_study_path`)
   and extract the paper's §4.2 values (`teachermodel.study.extract.extract`);
2. fit `teacher_v2` with the ``population`` and the ``calibrated`` prior
   (`teachermodel.model.fit_study`, NUTS with progress bars) and write both posterior files to
   ``FITS/catch_study_<prior>.nc`` (`teachermodel.model.posterior.save`);
3. diagnose both (`teachermodel.analysis.diagnostics.check`), measure their posterior predictive
   coverage (`teachermodel.model.predictive.coverage`), summarise both
   (`teachermodel.analysis.summary.participants`) and compare them
   (`teachermodel.analysis.compare.fits`: LOO, prior → posterior shift, the §6.2.3 Spearman table,
   self-knowledge);
4. draw the figures (`teachermodel.plots`): trace
   and rank plots, the forest plot of the attributes, the paper's Figure 5, posterior
   predictive checks, self-report calibration;
5. train Q-TAMER on the study's task (`teachermodel.training.sweep.train_conditions`, the JAX
   engine) with four
   teachers — the perfect teacher, no teacher, one fitted participant and new people from
   the population, the last two drawn anew for every seed
   (`teachermodel.training.conditions.PosteriorTeacher`) — and plot the learning curves
   (`teachermodel.plots.learning_curves`, Figure-3 style; numbers by
   `teachermodel.training.curves.summarize`).

Everything but the posterior files goes under ``OUT`` (default ``runs/demo``).  `run_pipeline`
returns the paths it made; the CLI prints them, one per line.

Settings (`Settings`): the full demo fits 4 chains × 1000 warm-up × 1000 draws (the fit's
defaults) with the fit's default likelihood (``auto``: here the exact `attribution`, sampled
with the assignment as a latent variable; `diagnose` says whether the fits meet its
thresholds) and trains 400
episodes × 5 seeds per teacher; ``--quick`` (`QUICK`) shrinks both to a smoke test.
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FULL", "PRIORS", "QUICK", "Demo", "Settings", "run_pipeline", "training_conditions"]

PRIORS = ("population", "calibrated")
"""The prior modes the demo fits (docs/model.md §5)."""


@dataclass(frozen=True)
class Settings:
    """How long the demo works: NUTS settings of both fits, and the training run."""

    chains: int = 4
    warmup: int = 1000
    draws: int = 1000
    likelihood: str = "auto"
    max_tree_depth: int = 10
    predictive_draws: int = 200
    prior_draws: int = 500
    episodes: int = 400
    seeds: int = 5

    def describe(self) -> str:
        """The settings in one line (printed with what the demo made)."""
        return (
            f"NUTS {self.chains} chains × {self.warmup} warm-up × {self.draws} draws, "
            f"{self.likelihood} likelihood; Q-TAMER {self.episodes} episodes × "
            f"{self.seeds} seeds per teacher"
        )


FULL = Settings()
"""``make demo``."""

QUICK = Settings(
    chains=2,
    warmup=25,
    draws=25,
    likelihood="latest",
    max_tree_depth=4,
    predictive_draws=4,
    prior_draws=20,
    episodes=20,
    seeds=1,
)
"""``teachermodel demo --quick``: a smoke test of every step (nothing converges; the
`latest` likelihood, which compiles in about half the time of the default's sampler)."""


@dataclass(frozen=True)
class Demo:
    """What `run_pipeline` made: every path (posterior files first), and its wall time per step."""

    artifacts: tuple[Path, ...]
    seconds: dict[str, float]
    settings: Settings


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _notes(step: str, notes) -> None:
    for note in dict.fromkeys(" ".join(str(n).split()) for n in notes):
        _say(f"warning ({step}): {note}")


def training_conditions(tree, participant: str | None = None, *, n_actions: int | None = None):
    """The demo's four teachers as `teachermodel.training.conditions.Condition` s.

    The perfect teacher (``"perfect"``), no teacher (``"none"``), a fitted participant of
    ``tree`` (default the first) and new people from its population; the last two are
    `teachermodel.training.conditions.PosteriorTeacher` s, one posterior draw per run.
    ``n_actions``: the task's action count (default the fitted study's).
    """
    from teachermodel import feedback
    from teachermodel.analysis import summary
    from teachermodel.training.conditions import Condition, PosteriorTeacher
    from teachermodel.training.teacher import SimulatedTeacher

    n_actions = summary.n_actions(tree) if n_actions is None else n_actions
    if participant is None:
        participant = str(tree["posterior"]["participant"].values[0])
    perfect = SimulatedTeacher(feedback.PERFECT_TEACHER, n_actions=n_actions, name="perfect")
    return [
        Condition("perfect", perfect),
        Condition("none", None),
        Condition(f"fitted {participant}", PosteriorTeacher(tree, participant, n_actions)),
        Condition("new person (population)", PosteriorTeacher(tree, None, n_actions)),
    ]


def run_pipeline(
    out="runs/demo",
    fits="fits",
    *,
    quick: bool = False,
    seed: int = 0,
    settings: Settings | None = None,
    study_dir=None,
    progress: bool = True,
) -> Demo:
    """Run the demo (see the module docstring); returns the `Demo` record of what it made.

    Parameters
    ----------
    out
        Folder of everything but the posterior files (created).
    fits
        Folder of the two posterior files (created).
    quick
        Use `QUICK` instead of `FULL` (ignored when ``settings`` is given).
    seed
        The one seed: of both fits, and the first of the training seeds (each run's seed
        also picks its teacher's posterior draw).
    study_dir
        Another study directory instead of the bundled one.
    progress
        NUTS and training progress bars (stderr).
    """
    import pandas as pd

    from teachermodel import plots, runtime
    from teachermodel.analysis import compare, diagnostics, summary
    from teachermodel.model import fit_study, make_config, posterior, predictive
    from teachermodel.outputs import write_table
    from teachermodel.plots import convergence
    from teachermodel.study import extract, logs, simulate
    from teachermodel.training import curves, sweep
    from teachermodel.training.qtamer import QTamerConfig

    runtime.ensure_configured()

    settings = settings or (QUICK if quick else FULL)
    out, fits = Path(out), Path(fits)
    figs = out / "figures"
    for folder in (out, fits, figs):
        folder.mkdir(parents=True, exist_ok=True)
    made: list[Path] = []
    seconds: dict[str, float] = {}
    clock = time.perf_counter()

    def step(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[name] = now - clock
        clock = now

    _say(f"demo: {settings.describe()}")
    study = logs.load(study_dir or simulate.bundled_study_path())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        extracted = extract.extract(study)
    _notes("extract", [w.message for w in caught])
    made.append(write_table(extracted, out / "extract.csv"))
    truth_file = Path(study.path) / "truth.csv"
    truth = pd.read_csv(truth_file) if truth_file.is_file() else None
    step("extract")

    trees, summaries = {}, {}
    for prior in PRIORS:
        _say(f"demo: fitting the {prior} prior ({len(study.participants)} participants)")
        config = make_config(
            prior=prior,
            likelihood=settings.likelihood,
            chains=settings.chains,
            warmup=settings.warmup,
            draws=settings.draws,
            max_tree_depth=settings.max_tree_depth,
            predictive_draws=settings.predictive_draws,
            prior_draws=settings.prior_draws,
        )
        path = posterior.save(
            fit_study(study, config, seed, progress_bar=progress), fits / f"catch_study_{prior}.nc"
        )
        made.insert(len(trees), path)
        trees[prior] = posterior.load(path)
        step(f"fit {prior}")

    for prior, tree in trees.items():
        result = diagnostics.check(tree)
        verdict = (
            "converged"
            if result.passed
            else f"NOT converged ({len(result.problems)} thresholds missed; first: "
            f"{result.problems[0]}; see diagnostics_{prior}.csv)"
        )
        _say(f"demo: diagnose {prior}: {verdict}")
        made.append(write_table(result.table, out / f"diagnostics_{prior}.csv"))
        checked = predictive.coverage(tree, level=0.9)
        share = float(checked["share"].iloc[-1])
        _say(
            f"demo: posterior predictive check {prior}: {share:.0%} of participant × "
            "statistic inside the 90% interval"
        )
        made.append(write_table(checked, out / f"ppc_coverage_{prior}.csv"))
        summaries[prior] = summary.participants(tree, seed=seed)
        made.append(write_table(summaries[prior], out / f"summary_{prior}.csv"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        comparison = compare.fits(trees, study)
    _notes("compare", [*comparison.notes, *(w.message for w in caught)])
    (out / "compare").mkdir(exist_ok=True)
    for name in ("elpd", "shift", "spearman", "self_knowledge"):
        table = getattr(comparison, name)
        if table is not None:
            made.append(write_table(table, out / "compare" / f"{name}.csv"))
    step("diagnose, summary, compare")

    _say("demo: figures")
    for prior, tree in trees.items():
        made.append(convergence.trace(tree, figs / f"trace_{prior}.png"))
        made.append(convergence.rank(tree, figs / f"rank_{prior}.png"))
        made.append(plots.ppc(tree, figs / f"ppc_{prior}.png"))
    made.append(plots.forest(summaries, figs / "forest.png", extracted=extracted, truth=truth))
    made.append(
        plots.figure5(extracted, summaries["population"], study.self_reports, figs / "figure5.png")
    )
    made.append(
        plots.calibration(
            trees["calibrated"], figs / "calibration.png", summary=summaries["calibrated"]
        )
    )
    step("figures")

    env_id = sweep.env_id(study.config.env_id)
    _say(f"demo: training Q-TAMER on {env_id}")
    conditions = training_conditions(trees["population"], n_actions=sweep.n_actions(env_id))
    plan = sweep.Sweep(
        env_id, conditions, range(seed, seed + settings.seeds), settings.episodes, QTamerConfig()
    )
    curves_path = sweep.train_conditions(plan, out / "training", progress=progress)
    tidy = pd.read_parquet(curves_path)
    window = min(100, max(1, settings.episodes // 8))  # the paper: 100 of 2000 episodes
    made.append(curves_path)
    made.append(
        write_table(curves.summarize(tidy, window=window), out / "training" / "summary.csv")
    )
    made.append(
        plots.learning_curves(
            tidy,
            figs / "learning_curves.png",
            window=window,
            title=f"Q-TAMER on {env_id.split('/')[-1]} with teachers from the fit\n"
            f"({settings.seeds} seeds: mean ± 1 sd over seeds)",
        )
    )
    step("training")
    return Demo(artifacts=tuple(made), seconds=seconds, settings=settings)
