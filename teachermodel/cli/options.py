"""The command-line options that several ``teachermodel`` commands share, each defined once
(typer's ``Annotated`` form: ``env: Env = None``)."""

from __future__ import annotations

from typing import Annotated

import typer

__all__ = ["Env", "Episodes", "NoCache"]

Env = Annotated[str | None, typer.Option("--env", metavar="ID", help="Env id (default Taxi).")]
"""``--env ID``: the Gymnasium env (default Taxi)."""

Episodes = Annotated[int, typer.Option("--episodes", min=1, metavar="E")]
"""``--episodes E``: training episodes per run."""

NoCache = Annotated[bool, typer.Option("--no-cache", help="No JAX compilation cache.")]
"""``--no-cache``: do not use JAX's persistent compilation cache."""
