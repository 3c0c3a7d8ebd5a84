"""The ``teachermodel`` command line: one thin command per public function.

Each command loads and validates its input, makes one library call, writes one artifact
atomically and prints its path.  Bad input raises `StudyError`, printed as one
``error: ...`` line on stderr with exit status 2 (never a traceback).  Heavy imports (JAX,
NumPyro, ArviZ) happen inside the commands so ``--help`` answers at once.
"""

from __future__ import annotations

import sys

import typer

from teachermodel.app.cli import app as study_app
from teachermodel.cli.options import NoCache
from teachermodel.cli.robustness import robustness_command
from teachermodel.cli.training import sweep_command, train_command
from teachermodel.errors import StudyError

__all__ = ["app", "main", "run"]

app = typer.Typer(
    name="teachermodel",
    help="Probabilistic models of human teachers for interactive RL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

app.add_typer(study_app, name="app")


@app.callback()
def _root() -> None:
    """Probabilistic models of human teachers for interactive RL."""


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; user errors become ``error: ...`` on stderr and exit status 2."""
    try:
        # with standalone_mode=False click returns the code of a `typer.Exit` instead of raising
        code = app(args=argv, standalone_mode=False)
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("error: aborted", file=sys.stderr)
        return 1
    except typer.TyperException as exc:  # usage errors: bad option, missing argument
        if type(exc).__name__ == "NoArgsIsHelpError":
            print(exc.format_message())
            return 0
        print(f"error: {exc.format_message()}", file=sys.stderr)
        return 2
    return code if isinstance(code, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


# ---- commands ---------------------------------------------------------------------------
# Each command is added below as its own function; keep them a few lines each.


@app.command()
def version() -> None:
    """Print the package version."""
    from teachermodel import __version__

    print(__version__)


@app.command("extract")
def extract_command(
    study_dir: str = typer.Argument(..., metavar="STUDY_DIR", help="Study directory."),
    out: str | None = typer.Option(None, "--out", metavar="FILE.csv", help="Write a CSV here."),
) -> None:
    """The paper's §4.2 point estimates of the five attributes, one row per participant."""
    import warnings
    from pathlib import Path

    from teachermodel.outputs import write_table
    from teachermodel.study import logs
    from teachermodel.study.extract import extract

    if out is not None and not Path(out).parent.is_dir():
        raise StudyError("output directory does not exist", file=Path(out).parent)
    study = logs.load(study_dir)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = extract(study)
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    if out is not None:
        print(write_table(table, out))
        return
    from rich.console import Console
    from rich.table import Table

    view = Table(*table.columns, title=f"§4.2 attributes of {study_dir}")
    for row in table.itertuples(index=False):
        view.add_row(row[0], *(f"{value:.3f}" for value in row[1:]))
    Console().print(view)


@app.command("simulate-study")
def simulate_study_command(
    out_dir: str = typer.Argument(..., metavar="OUT_DIR", help="Study directory to write."),
    participants: int = typer.Option(
        22, "--participants", min=1, metavar="N", help="Number of simulated participants."
    ),
    seed: int = typer.Option(..., "--seed", min=0, metavar="S", help="Random seed."),
    population: str | None = typer.Option(
        None, "--population", metavar="FILE.toml", help="Population file (default: study_v1)."
    ),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a non-empty OUT_DIR."),
) -> None:
    """A synthetic §5 study: catching task, partly trained robot, presses, self-reports."""
    from teachermodel.study import simulate

    print(simulate.create_study(out_dir, participants, seed, population, overwrite=overwrite))


@app.command("fit")
def fit_command(
    study_dir: str = typer.Argument(..., metavar="STUDY_DIR", help="Study directory."),
    out: str = typer.Option(..., "--out", metavar="FILE.nc", help="Posterior file to write."),
    prior: str = typer.Option(
        "population", "--prior", help="Prior mode: population, self-report or calibrated."
    ),
    likelihood: str = typer.Option(
        "auto",
        "--likelihood",
        help="auto (attribution where some press can answer several "
        "actions, else latest), latest or attribution.",
    ),
    sampler: str = typer.Option(
        "gibbs",
        "--sampler",
        help="For attribution: gibbs (NUTS within Gibbs over which "
        "action each press answers) or nuts (NUTS on the marginal; slow).",
    ),
    chains: int = typer.Option(4, "--chains", min=1, help="NUTS chains (run in parallel)."),
    warmup: int = typer.Option(1000, "--warmup", min=1, help="Warm-up iterations per chain."),
    draws: int = typer.Option(1000, "--draws", min=1, help="Kept draws per chain."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed."),
    model: str | None = typer.Option(
        None, "--model", metavar="FILE.toml", help="Fit spec replacing models/fit/teacher_v2.toml."
    ),
    no_cache: NoCache = False,
) -> None:
    """Fit the hierarchical teacher model (MCMC) and write one posterior file."""
    from pathlib import Path

    from teachermodel import runtime
    from teachermodel.model import fit_study, make_config, posterior
    from teachermodel.model.config import chain_devices
    from teachermodel.study import logs

    runtime.configure(cpu_devices=chain_devices(), compilation_cache=not no_cache)
    if not Path(out).parent.is_dir():
        raise StudyError("output directory does not exist", file=Path(out).parent)
    config = make_config(
        model,
        prior=prior,
        likelihood=likelihood,
        sampler=sampler,
        chains=chains,
        warmup=warmup,
        draws=draws,
    )
    study = logs.load(study_dir)
    print(posterior.save(fit_study(study, config, seed), out))


# ---- diagnose, summary, compare (posterior files) ---------------------------------------


def _print_frame(frame, title: str, digits: int = 3) -> None:
    """Print a DataFrame as a rich table (floats to ``digits`` decimals, NaN as ``-``)."""
    from rich.console import Console
    from rich.table import Table

    view = Table(*map(str, frame.columns), title=title)
    for row in frame.itertuples(index=False):
        view.add_row(
            *(
                "-"
                if isinstance(v, float) and v != v
                else f"{v:.{digits}f}"
                if isinstance(v, float)
                else str(v)
                for v in row
            )
        )
    Console(width=200).print(view)


@app.command("diagnose")
def diagnose_command(
    file: str = typer.Argument(..., metavar="FILE.nc", help="Posterior file."),
    strict: bool = typer.Option(False, "--strict", help="Exit 1 when a threshold is missed."),
) -> None:
    """Convergence table: R-hat (rank-normalised) <= 1.01, bulk and tail ESS >= 100 per chain,
    no divergences, E-BFMI >= 0.3 per chain.  --strict: exit status 1 when any is missed."""
    from teachermodel.analysis import diagnostics
    from teachermodel.model import posterior

    result = diagnostics.check(posterior.load(file))
    t = result.thresholds
    _print_frame(
        result.table,
        f"convergence of {file} ({result.n_chains} chains x {result.n_draws} draws)",
        digits=3,
    )
    bfmi = ", ".join(f"{v:.2f}" for v in result.bfmi) or "not recorded (no energy)"
    print(
        f"thresholds: R-hat <= {t.rhat_max}, ESS bulk/tail >= {result.ess_min} "
        f"({t.ess_per_chain} per chain), divergences <= {t.max_divergences}, "
        f"E-BFMI >= {t.bfmi_min}"
    )
    print(f"divergences: {result.divergences}; E-BFMI per chain: {bfmi}")
    print("converged" if result.passed else f"NOT converged ({len(result.problems)} problems)")
    for problem in result.problems:
        print(f"  {problem}")
    if strict and not result.passed:
        raise typer.Exit(1)


@app.command("summary")
def summary_command(
    file: str = typer.Argument(..., metavar="FILE.nc", help="Posterior file."),
    out: str | None = typer.Option(None, "--out", metavar="FILE.csv", help="Write a CSV here."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the new_participant row."),
) -> None:
    """Posterior mean and 90% equal-tailed interval of each participant's attributes, plus
    the population median and a new participant (columns as in extract, *_lo/*_hi)."""
    from pathlib import Path

    from teachermodel.analysis import summary
    from teachermodel.model import posterior
    from teachermodel.outputs import write_table

    if out is not None and not Path(out).parent.is_dir():
        raise StudyError("output directory does not exist", file=Path(out).parent)
    table = summary.participants(posterior.load(file), seed=seed)
    if out is not None:
        print(write_table(table, out))
        return
    from teachermodel.attributes import ATTRIBUTES

    cells = table[["participant"]].copy()
    for a in ATTRIBUTES:
        cells[a] = [
            f"{m:.3f} [{lo:.3f}, {hi:.3f}]"
            for m, lo, hi in zip(table[a], table[f"{a}_lo"], table[f"{a}_hi"], strict=True)
        ]
    _print_frame(cells, f"posterior mean [90% interval] of {file}")


@app.command("compare")
def compare_command(
    files: list[str] = typer.Argument(  # noqa: B008 (typer's declaration style)
        ..., metavar="FILE.nc...", help="Posterior files."
    ),
    study_dir: str | None = typer.Option(
        None, "--study", metavar="DIR", help="The fitted study: adds the Spearman table."
    ),
    out_dir: str | None = typer.Option(
        None, "--out-dir", metavar="DIR", help="Write elpd/shift/spearman/self_knowledge CSVs."
    ),
    unit: str = typer.Option(
        "session",
        "--unit",
        metavar="session|participant",
        help="What one LOO term leaves out (participant LOO has high "
        "Pareto k when each person has many actions).",
    ),
) -> None:
    """LOO/ELPD of the fits, prior->posterior shift, Spearman table of self-reports (paper
    §6.2.3, with --study) and self-knowledge parameters of calibrated fits."""
    import warnings
    from pathlib import Path

    from teachermodel.analysis import compare
    from teachermodel.model import posterior
    from teachermodel.outputs import write_table
    from teachermodel.study import logs

    if out_dir is not None and not Path(out_dir).is_dir():
        raise StudyError("output directory does not exist", file=out_dir)
    stems = [Path(f).stem for f in files]
    names = [s if stems.count(s) == 1 else f for s, f in zip(stems, files, strict=True)]
    trees = {n: posterior.load(f) for n, f in zip(names, files, strict=True)}
    study = None if study_dir is None else logs.load(study_dir)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = compare.fits(trees, study, unit=unit)
    for note in [*result.notes, *(str(w.message) for w in caught)]:
        print(f"warning: {note}", file=sys.stderr)
    tables = {
        "elpd": result.elpd,
        "shift": result.shift,
        "spearman": result.spearman,
        "self_knowledge": result.self_knowledge,
    }
    if out_dir is not None:
        for name, table in tables.items():
            if table is not None:
                print(write_table(table, Path(out_dir) / f"{name}.csv"))
        return
    _print_frame(result.elpd, f"PSIS-LOO, one {unit} left out (best first)")
    for name in names:
        shift = result.shift[result.shift["fit"] == name]
        cell = [
            f"{a:+.3f} ({b:.2f})" for a, b in zip(shift["shift"], shift["sd_ratio"], strict=True)
        ]
        wide = shift.assign(cell=cell).pivot(
            index="participant", columns="attribute", values="cell"
        )
        _print_frame(
            wide[list(dict.fromkeys(shift["attribute"]))].reset_index(),
            f"{name}: posterior - prior mean (posterior/prior sd)",
        )
    if result.spearman is not None:
        _print_frame(result.spearman, "Spearman: self-report vs fitted / extracted (§6.2.3)")
    if result.self_knowledge is not None:
        _print_frame(result.self_knowledge, "self-knowledge (calibrated): 90% intervals")


# ---- Q-TAMER training, sweeps and robustness (teachermodel.cli.training, .robustness) -----

app.command("train")(train_command)
app.command("sweep")(sweep_command)
app.command("robustness")(robustness_command)


# ---- demo: the whole pipeline on the bundled study (teachermodel.demo) ------------------


@app.command("demo")
def demo_command(
    out: str = typer.Option(
        "runs/demo", "--out", metavar="DIR", help="Tables, figures and training curves go here."
    ),
    fits: str = typer.Option("fits", "--fits", metavar="DIR", help="Posterior files go here."),
    quick: bool = typer.Option(False, "--quick", help="Tiny settings (a smoke test)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed."),
    no_cache: NoCache = False,
) -> None:
    """Extract, fit (population and calibrated priors), diagnose, summarise, compare, plot
    and train Q-TAMER with fitted teachers on the bundled study; prints what it made."""
    from teachermodel import demo, runtime
    from teachermodel.model.config import chain_devices

    runtime.configure(cpu_devices=chain_devices(), compilation_cache=not no_cache)
    result = demo.run_pipeline(out, fits, quick=quick, seed=seed)
    steps = ", ".join(f"{name} {s:.0f} s" for name, s in result.seconds.items())
    print(f"made ({result.settings.describe()}; {steps}):", file=sys.stderr)
    for path in result.artifacts:
        print(path)
