"""The ``teachermodel`` command line: one thin command per public function.

Each command loads and validates its input, makes one library call, writes one artifact
atomically and prints its path.  Bad input raises `StudyError`, printed as one
``error: ...`` line on stderr with exit status 2 (never a traceback).  Heavy imports (JAX,
NumPyro, ArviZ) happen inside the commands so ``--help`` answers at once.
"""

from __future__ import annotations

import sys

import typer

from teachermodel.errors import StudyError

app = typer.Typer(
    name="teachermodel",
    help="Probabilistic models of human teachers for interactive RL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Probabilistic models of human teachers for interactive RL."""


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; user errors become ``error: ...`` on stderr and exit status 2."""
    try:
        app(args=argv, standalone_mode=False)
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
    return 0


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

    from teachermodel import logs
    from teachermodel.extract import extract

    if out is not None and not Path(out).parent.is_dir():
        raise StudyError("output directory does not exist", file=Path(out).parent)
    study = logs.load(study_dir)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = extract(study)
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    if out is not None:
        print(logs.write_table(table, out))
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
    participants: int = typer.Option(22, "--participants", min=1, metavar="N",
                                     help="Number of simulated participants."),
    seed: int = typer.Option(..., "--seed", min=0, metavar="S", help="Random seed."),
    population: str | None = typer.Option(None, "--population", metavar="FILE.toml",
                                          help="Population file (default: study_v1)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a non-empty OUT_DIR."),
) -> None:
    """A synthetic §5 study: catching task, partly trained robot, presses, self-reports."""
    from teachermodel import simulate

    print(simulate.run(out_dir, participants, seed, population, overwrite=overwrite))
