"""How every output is written: atomically, so a reader (or a process killed half-way)
never leaves or sees a half-written file or folder.

`atomic_file` hands out a hidden temporary file beside the target, created exclusively (never
someone else's file or link) with the permissions of any new file (``0o666`` less the umask),
and moves it onto the target with `os.replace` once the block succeeds; `atomic_directory`
does the same for a folder, moving a non-empty old one aside first.  On any error (or
interruption) the temporary is removed and the target is left as it was.  `write_text` and
`write_table` (a table as CSV or Parquet, by the suffix) write one file through `atomic_file`.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["atomic_directory", "atomic_file", "write_table", "write_text"]


def _sibling(path: Path, kind: str) -> Path:
    """A hidden, unique name beside ``path`` ending in ``.kind``, so that a temporary a killed
    process leaves behind never matches the target's pattern (``*.parquet``, ``*.png``)."""
    return path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.{kind}")


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; it replaces ``path`` when the block succeeds.

    The temporary exists (empty) when the block starts, so writers that overwrite files
    (NetCDF, Parquet, matplotlib) can use it as is; its name ends in ``.tmp``, so give
    writers that go by the suffix the format explicitly.
    """
    path = Path(path)
    tmp = _sibling(path, "tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_directory(out: str | Path) -> Iterator[Path]:
    """Yield an empty staging folder to fill; it becomes ``out`` when the block succeeds.

    A missing parent of ``out`` is created.  An existing, non-empty ``out`` is moved aside,
    replaced and then deleted; an empty one is simply replaced.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = _sibling(out, "stage")
    stage.mkdir()
    try:
        yield stage
        if out.is_dir() and any(out.iterdir()):
            old = _sibling(out, "old")
            os.replace(out, old)
            os.replace(stage, out)
            shutil.rmtree(old)
        else:
            os.replace(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (`atomic_file`); returns the path."""
    path = Path(path)
    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_table(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write one table as CSV or Parquet (by ``path``'s suffix, no index) atomically
    (`atomic_file`); returns the path. Every table of the package is written by it."""
    path = Path(path)
    with atomic_file(path) as tmp:
        if path.suffix == ".parquet":
            frame.to_parquet(tmp, index=False)
        else:
            frame.to_csv(tmp, index=False)
    return path
