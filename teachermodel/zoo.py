"""The model zoo: where the versioned TOML files of ``models/`` are read from.

A source checkout (and an editable install of it) reads the repository's top-level
``models/``; a wheel carries the same files as ``teachermodel/models/`` (``package-dir`` in
``pyproject.toml``), so an installed package finds them without the checkout.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["path"]

_PACKAGE = Path(__file__).resolve().parent


def path(*parts: str) -> Path:
    """A folder or file of the zoo, e.g. ``path("fit", "teacher_v2.toml")``.

    Parameters
    ----------
    *parts : str
        Path components below ``models/``.

    Returns
    -------
    Path
        Below the installed copy (``teachermodel/models``) when there is one, else below
        the checkout's ``models/``.
    """
    installed = _PACKAGE / "models"
    root = installed if installed.is_dir() else _PACKAGE.parent / "models"
    return root.joinpath(*parts)
