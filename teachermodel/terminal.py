"""The progress line every long command draws on a terminal (rich), one layout for all.

``description ━━━━╸━━ done/total  <fields>  elapsed < left``; where the stream is not a
terminal (a log file) `bar` gives ``None`` and the caller prints plain lines instead.
"""

from __future__ import annotations

__all__ = ["bar"]


def bar(stream, lead, *fields):
    """A started `rich.progress.Progress` on ``stream``, or ``None`` off a terminal.

    Parameters
    ----------
    stream
        Where to draw (a text stream).
    lead
        The line's start: a rich column or a format string such as ``"{task.description}"``.
    *fields
        Format strings of the columns after the count, e.g. ``"step {task.fields[step]}"``.
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(file=stream)
    if not console.is_terminal:
        return None
    progress = Progress(
        TextColumn(lead) if isinstance(lead, str) else lead,
        BarColumn(),
        MofNCompleteColumn(),
        *(TextColumn(f) for f in fields),
        TimeElapsedColumn(),
        TextColumn("<"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )
    progress.start()
    return progress
