"""Study directories: load and validate them, write them atomically.

A study directory holds ``actions``, ``presses`` and optionally ``self_reports``, each as
``.csv`` or ``.parquet`` (not both), and an optional ``study.toml``.  Validation runs in two
layers: the pandera schemas of `teachermodel.study.schema` (columns, types, NaN, ranges), then the
semantic checks here (duplicate keys, action times, sessions and participants that tables
disagree on).  Every problem is one `StudyError` naming the file, the column and the first
offending 1-based data rows of the file as written (the header is row 0).

Participant and session ids are always text: CSV columns are read as strings (``"007"`` stays
``"007"``), integer ids in Parquet files are converted with `str`.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
import pydantic

from teachermodel.errors import StudyError, from_validation
from teachermodel.outputs import atomic_directory, write_table
from teachermodel.study.schema import validate

__all__ = ["Study", "StudyConfig", "load", "write"]

TABLES = ("actions", "presses", "self_reports")
_IDS = ["participant", "session"]
_SORT = {
    "actions": ["participant", "session", "step"],
    "presses": ["participant", "session", "t"],
    "self_reports": ["participant"],
}
_ANNOTATE = "fill rank and optimal from q_star with teachermodel.envs.annotate(actions, q)"


class StudyConfig(pydantic.BaseModel):
    """The task a study was run on, from the optional ``study.toml``; every key optional.

    Attributes
    ----------
    env_id
        Gymnasium id of the task, e.g. ``"teachermodel/CatchSphero-v0"``.
    n_actions
        Size of the action set ``|A|`` (at least 2).
    action_duration
        Nominal duration of one robot action, in seconds.
    """

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True, strict=True)

    env_id: str | None = None
    n_actions: int | None = pydantic.Field(default=None, ge=2)
    action_duration: float | None = pydantic.Field(default=None, gt=0, allow_inf_nan=False)


@dataclass(frozen=True, eq=False)
class Study:
    """A validated study.

    Attributes
    ----------
    actions
        One row per robot action, sorted by (participant, session, step), default index;
        ``optimal`` is always present (derived as ``rank == 1`` when the file lacks it).
    presses
        One row per press, sorted by (participant, session, t), default index.
    self_reports
        One row per participant who reported, sorted by participant; NaN where a value was
        not reported.  None when the study has no self-reports.
    config
        The `StudyConfig` of ``study.toml`` (all None when the file is absent).
    path
        The study directory.
    sha256
        Hex digest identifying the table files' contents (see `load`).
    """

    actions: pd.DataFrame
    presses: pd.DataFrame
    self_reports: pd.DataFrame | None
    config: StudyConfig
    path: Path
    sha256: str

    @property
    def n_actions(self) -> int:
        """``|A|``: the config's ``n_actions``, else the largest action index plus one."""
        if self.config.n_actions is not None:
            return self.config.n_actions
        return int(self.actions["action"].max()) + 1

    @property
    def participants(self) -> tuple[str, ...]:
        """The participant ids, sorted."""
        return tuple(sorted(self.actions["participant"].unique()))


def load(study_dir) -> Study:
    """Read and validate a study directory.

    Parameters
    ----------
    study_dir
        Directory with ``actions``, ``presses`` and optionally ``self_reports`` tables
        (``.csv`` or ``.parquet``) and an optional ``study.toml``.

    Returns
    -------
    Study
        ``sha256`` is computed over the table files present, in the order actions, presses,
        self_reports, each contributing its file name, a NUL byte, its size and its bytes;
        ``study.toml`` is not included.

    Raises
    ------
    StudyError
        For the first problem found (a missing file or column, an unknown column, an
        unreadable file, a bad value, duplicate keys, action times that do not increase,
        presses in unknown sessions, self-reports of unknown participants, an unknown or
        ill-typed ``study.toml`` key).
    """
    path = Path(study_dir)
    if not path.is_dir():
        raise StudyError("no such study directory", file=path)
    files = {table: _find(path, table, required=table != "self_reports") for table in TABLES}
    config = _read_config(path / "study.toml")
    frames = {table: None if f is None else _read(f) for table, f in files.items()}
    actions, presses, self_reports = _check(frames, files, config)
    digest = hashlib.sha256()
    for f in files.values():
        if f is not None:
            data = f.read_bytes()
            digest.update(f.name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return Study(actions, presses, self_reports, config, path, digest.hexdigest())


def write(
    out_dir,
    actions: pd.DataFrame,
    presses: pd.DataFrame,
    self_reports: pd.DataFrame | None = None,
    config: StudyConfig | None = None,
    *,
    overwrite: bool = False,
    format: Literal["csv", "parquet"] = "csv",
) -> Path:
    """Validate the tables and write them as a study directory, atomically.

    The files are written into a fresh hidden directory next to ``out_dir`` which then
    replaces it with `os.replace`, so a reader never sees a half-written study.

    Parameters
    ----------
    out_dir
        The study directory to create.  An existing empty directory is replaced; a non-empty
        one only with ``overwrite=True``.
    actions, presses, self_reports
        The tables; rows are written sorted as `load` returns them.
    config
        Written as ``study.toml`` when given.
    overwrite
        Replace an existing non-empty ``out_dir``.
    format
        ``"csv"`` or ``"parquet"``.

    Returns
    -------
    pathlib.Path
        ``out_dir``.

    Raises
    ------
    StudyError
        When the tables would not load back, or ``out_dir`` exists and may not be replaced.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StudyError("exists and is not a directory", file=out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise StudyError("directory exists and is not empty (pass overwrite=True)", file=out)
    config = config or StudyConfig()
    given = {"actions": actions, "presses": presses, "self_reports": self_reports}
    names = {t: None if f is None else out / f"{t}.{format}" for t, f in given.items()}
    frames = {t: None if f is None else f.reset_index(drop=True) for t, f in given.items()}
    tables = dict(zip(TABLES, _check(frames, names, config), strict=True))
    with atomic_directory(out) as stage:
        for table, frame in tables.items():
            if frame is not None:
                write_table(frame, stage / f"{table}.{format}")
        settings = config.model_dump(exclude_none=True)
        if settings:
            text = "".join(f"{key} = {json.dumps(value)}\n" for key, value in settings.items())
            (stage / "study.toml").write_text(text)
    return out


# ---- reading ------------------------------------------------------------------------------


def _find(study_dir: Path, table: str, required: bool) -> Path | None:
    csv, parquet = study_dir / f"{table}.csv", study_dir / f"{table}.parquet"
    if csv.exists() and parquet.exists():
        raise StudyError(f"both {csv.name} and {parquet.name} exist; keep one", file=study_dir)
    if csv.exists() or parquet.exists():
        return csv if csv.exists() else parquet
    if required:
        raise StudyError(f"required file is missing (or {parquet.name})", file=csv)
    return None


def _read(path: Path) -> pd.DataFrame:
    try:
        if path.suffix == ".csv":
            frame = pd.read_csv(path, dtype={name: str for name in _IDS})
        else:
            frame = pd.read_parquet(path)
            for name in _IDS:
                if name in frame and pd.api.types.is_integer_dtype(frame[name]):
                    frame[name] = frame[name].astype(str)
    except pd.errors.EmptyDataError:
        raise StudyError("file is empty (expected a header row)", file=path) from None
    except (pd.errors.ParserError, OSError, ValueError) as exc:
        raise StudyError(f"cannot read table: {_short(exc)}", file=path) from None
    if path.suffix == ".csv" and len(frame.columns) == 1:
        header = str(frame.columns[0])
        for sep, name in ((";", "semicolons"), ("\t", "tabs"), ("|", "bars")):
            if sep in header:
                raise StudyError(
                    f"one column only: the fields seem separated by {name}; "
                    "write the file with commas",
                    file=path,
                )
    return frame.reset_index(drop=True)


def _short(exc: BaseException, limit: int = 200) -> str:
    """An exception's message on one line, cut to ``limit`` characters."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _read_config(path: Path) -> StudyConfig:
    if not path.exists():
        return StudyConfig()
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(f"not UTF-8 text (byte {exc.start})", file=path) from None
    except OSError as exc:
        raise StudyError(f"cannot read: {exc.strerror or _short(exc)}", file=path) from None
    try:
        return StudyConfig.model_validate(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"not valid TOML: {exc}", file=path) from None
    except pydantic.ValidationError as exc:

        def line(error) -> str:
            key = re.escape(str(error["loc"][0]))
            match = re.search(rf"^[ \t]*{key}[ \t]*=", text, re.MULTILINE)
            return f", line {text.count(chr(10), 0, match.start()) + 1}" if match else ""

        raise from_validation(
            exc, "key", file=path, allowed=StudyConfig.model_fields, where=line
        ) from None


# ---- semantic checks ----------------------------------------------------------------------


def _check(frames: dict, files: dict, config: StudyConfig) -> tuple:
    """Schema, then semantic checks; return the sorted (actions, presses, self_reports)."""
    raw = frames["actions"]
    if "rank" not in raw.columns:
        raise StudyError(
            f"required column is missing; {_ANNOTATE}", file=files["actions"], column="rank"
        )
    actions = validate(raw, "actions", files["actions"])
    presses = validate(frames["presses"], "presses", files["presses"])
    reports = frames["self_reports"]
    if reports is not None:
        reports = validate(reports, "self_reports", files["self_reports"])
    if actions.empty:
        raise StudyError("the study has no actions", file=files["actions"])
    if "optimal" not in actions.columns:
        actions = actions.assign(optimal=actions["rank"] == 1.0)
    _check_actions(actions, files["actions"], config)
    _check_presses(presses, actions, files["presses"])
    if reports is not None:
        _check_self_reports(reports, actions, files["self_reports"])
        reports = _sorted(reports, "self_reports")
    return _sorted(actions, "actions"), _sorted(presses, "presses"), reports


def _sorted(frame: pd.DataFrame, table: str) -> pd.DataFrame:
    return frame.sort_values(_SORT[table], kind="stable", ignore_index=True)


def _rows(mask) -> list[int]:
    """1-based data rows where ``mask`` holds (frames keep their file-order RangeIndex)."""
    return [int(i) + 1 for i in np.flatnonzero(np.asarray(mask))]


def _refuse(mask, frame: pd.DataFrame, message, *, file, column: str) -> None:
    """Raise a `StudyError` naming ``column`` and the rows of ``frame`` where ``mask``
    holds, if any; ``message`` is the text, or a function of the first such row."""
    mask = np.asarray(mask, dtype=bool)
    if mask.any():
        text = message(frame.loc[mask].iloc[0]) if callable(message) else message
        raise StudyError(text, file=file, column=column, rows=_rows(mask))


def _check_actions(actions: pd.DataFrame, file, config: StudyConfig) -> None:
    keys = _SORT["actions"]
    _refuse(
        actions.duplicated(keys, keep=False),
        actions,
        lambda row: (
            "duplicate (participant, session, step) = "
            f"({row['participant']!r}, {row['session']!r}, {int(row['step'])})"
        ),
        file=file,
        column="step",
    )
    ordered = actions.sort_values(keys, kind="stable")
    gaps = ordered.groupby(_IDS, sort=False)["t_start"].diff()
    _refuse(
        (gaps <= 0).reindex(actions.index),
        actions,
        lambda row: f"t_start does not increase with step in session {tuple(row[_IDS])}",
        file=file,
        column="t_start",
    )
    if config.n_actions is not None:
        _refuse(
            actions["action"] >= config.n_actions,
            actions,
            f"action index not below n_actions = {config.n_actions} of study.toml",
            file=file,
            column="action",
        )


def _check_presses(presses: pd.DataFrame, actions: pd.DataFrame, file) -> None:
    sessions = set(zip(actions["participant"], actions["session"], strict=True))
    unknown = np.fromiter(
        (
            key not in sessions
            for key in zip(presses["participant"], presses["session"], strict=True)
        ),
        bool,
        len(presses),
    )
    _refuse(
        unknown,
        presses,
        lambda row: (
            f"press in no known session: (participant, session) {tuple(row[_IDS])} has no actions"
        ),
        file=file,
        column="session",
    )


def _check_self_reports(reports: pd.DataFrame, actions: pd.DataFrame, file) -> None:
    _refuse(
        reports.duplicated("participant", keep=False),
        reports,
        "duplicate participant (one self-report per participant)",
        file=file,
        column="participant",
    )
    _refuse(
        ~reports["participant"].isin(actions["participant"].unique()),
        reports,
        lambda row: (
            f"self-report of unknown participant {row['participant']!r} (not in the actions)"
        ),
        file=file,
        column="participant",
    )
