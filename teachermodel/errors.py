"""Error types shared by the package.

`StudyError` is the one error for bad user input (a study directory, a posterior file, a
config).  Its message is a single line naming the file, the column and the first offending
rows; the CLI prints it as ``error: <message>`` and exits with status 2.
"""

from __future__ import annotations

__all__ = ["StudyError", "format_rows", "from_validation"]


def format_rows(rows, limit: int = 5) -> str:
    """Render the first offending row numbers as ``"rows 3, 7, 9 (and 4 more)"``.

    Row numbers are 1-based data rows as a person reading the file counts them (the header
    is row 0).
    """
    rows = [int(r) for r in rows]
    head = ", ".join(str(r) for r in rows[:limit])
    more = f" (and {len(rows) - limit} more)" if len(rows) > limit else ""
    return f"row{'s' if len(rows) != 1 else ''} {head}{more}"


class StudyError(ValueError):
    """Bad user input: a one-line message naming file, column and rows.

    Parameters
    ----------
    message
        What is wrong, in one line.
    file, column
        Where; included in the rendered message when given.
    rows
        1-based data rows of the first offenders.
    """

    def __init__(self, message: str, *, file=None, column=None, rows=None):
        self.file = None if file is None else str(file)
        self.column = column
        self.rows = None if rows is None else [int(r) for r in rows]
        parts = []
        if self.file is not None:
            parts.append(self.file)
        if column is not None:
            parts.append(f"column '{column}'")
        if self.rows:
            parts.append(format_rows(self.rows))
        where = ", ".join(parts)
        text = f"{where}: {message}" if where else message
        super().__init__(" ".join(text.split()))


def from_validation(exc, what: str, *, file=None, allowed=None, where=None) -> StudyError:
    """A pydantic ``ValidationError`` as the one-line `StudyError` every config reader gives.

    The first problem is named, a misspelt key first (it also explains a "missing" one):
    ``<what> '<key>'<where>: <message> (found <value>) (and N more problems)``.

    Parameters
    ----------
    exc
        The ``pydantic.ValidationError``.
    what
        How the message names a key: ``"key"``, ``"fit setting"``, ...
    file
        The file the values came from.
    allowed
        The valid keys, listed when a key is unknown.
    where
        ``where(error) -> str`` adds a location to the key, e.g. ``", line 3"``.
    """
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    key = ".".join(str(part) for part in first["loc"]) or "(top level)"
    if first["type"] == "extra_forbidden":
        message = "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    elif first["type"] == "missing":
        message = first["msg"]
    else:
        message = f"{first['msg']} (found {first['input']!r})"
    more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
    place = where(first) if where is not None else ""
    return StudyError(f"{what} '{key}'{place}: {message}{more}", file=file)
