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
