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
    except Exception as exc:  # click usage errors carry their own exit code
        import click

        if isinstance(exc, click.ClickException):
            print(f"error: {exc.format_message()}", file=sys.stderr)
            return exc.exit_code
        raise
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


# ---- commands ---------------------------------------------------------------------------
# Each command is added below as its own function; keep them a few lines each.
