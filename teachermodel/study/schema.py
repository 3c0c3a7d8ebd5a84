"""Pandera schemas of the three study tables and their one-error validation.

`validate` checks one table against its schema (column presence, no unknown columns, types,
NaN, ranges) and turns pandera's lazy error report into one `StudyError` naming the file,
the column and the first offending rows.  Semantic checks across rows and tables (duplicate
keys, action times, unknown sessions) live in `teachermodel.study.logs`.

Row numbers are 1-based data rows as a person reading the file counts them (the header is
row 0): the frame's positional index plus one.  Frames must therefore arrive with a default
``RangeIndex``, in file order.

Types are checked strictly, never silently fixed, with two lossless exceptions: an integer
column read as floats that are all whole numbers (``3.0``) becomes ``int64``, and a float
column read as integers becomes ``float64``.  ``optimal`` must be ``True``/``False``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pandera.pandas as pa

from teachermodel.errors import StudyError

__all__ = ["ACTIONS", "PRESSES", "SELF_REPORTS", "SCHEMAS", "validate"]


def _whole_floats_to_int(series: pd.Series) -> pd.Series:
    """Turn a float column holding only whole numbers into ``int64`` (lossless)."""
    if pd.api.types.is_float_dtype(series) and series.notna().all() and (series % 1 == 0).all():
        return series.astype("int64")
    return series


def _table(name: str, columns: list[pa.Column]) -> pa.DataFrameSchema:
    return pa.DataFrameSchema({column.name: column for column in columns}, name=name)


def _id(name: str) -> pa.Column:
    return pa.Column(str, name=name)


def _int(name: str, *checks: pa.Check) -> pa.Column:
    return pa.Column("int64", list(checks), name=name, parsers=pa.Parser(_whole_floats_to_int))


def _float(name: str, *checks: pa.Check, nullable: bool = False) -> pa.Column:
    return pa.Column("float64", list(checks), name=name, coerce=True, nullable=nullable)


_UNIT = pa.Check.in_range(0.0, 1.0, error="must lie in [0, 1]")
_FINITE = pa.Check(np.isfinite, error="must be finite")

ACTIONS = _table(
    "actions",
    [
        _id("participant"),
        _id("session"),
        _int("step", pa.Check.ge(0, error="must be >= 0")),
        _int("state"),
        _int("action", pa.Check.ge(0, error="must be >= 0")),
        _float("t_start", _FINITE),
        _float("duration", _FINITE, pa.Check.gt(0.0, error="must be > 0 seconds")),
        _float("rank", _UNIT),
        pa.Column(bool, name="optimal", required=False),
    ],
)

PRESSES = _table(
    "presses",
    [
        _id("participant"),
        _id("session"),
        _float("t", _FINITE),
        _int("value", pa.Check.isin([-1, 1], error="must be -1 or +1")),
    ],
)

SELF_REPORTS = _table(
    "self_reports",
    [
        _id("participant"),
        _float("frequency", _UNIT, nullable=True),
        _float("delay", _FINITE, pa.Check.ge(0.0, error="must be >= 0 seconds"), nullable=True),
        _float("strictness", _UNIT, nullable=True),
        _float("bias", _UNIT, nullable=True),
        _float("accuracy", _UNIT, nullable=True),
    ],
)

#: Schema of each table, by table name (also the file stem).
SCHEMAS = {"actions": ACTIONS, "presses": PRESSES, "self_reports": SELF_REPORTS}

_KIND = {"int": "an integer", "float": "a number", "bool": "True or False", "str": "text"}


def validate(frame: pd.DataFrame, table: str, file) -> pd.DataFrame:
    """Validate one study table; return it with its columns in their declared dtypes.

    Parameters
    ----------
    frame
        The table as read, in file order, with a default ``RangeIndex``.
    table
        ``"actions"``, ``"presses"`` or ``"self_reports"``.
    file
        The file it came from, named in the error.

    Returns
    -------
    pandas.DataFrame
        The validated frame, its columns in file order.

    Raises
    ------
    StudyError
        For the first problem found: a missing column, an unknown column (a misspelt name is
        an error, not a silently ignored column), a value of the wrong type, a NaN, or a value
        out of range, with the first offending rows.
    """
    schema = SCHEMAS[table]
    _check_columns(frame, schema, file)
    if frame.empty:  # a header-only CSV has no values to infer types from
        declared = {name: col.dtype.type for name, col in schema.columns.items()}
        frame = frame.astype({name: declared[name] for name in frame.columns if name in declared})
    try:
        return schema.validate(frame, lazy=True)
    except pa.errors.SchemaErrors as exc:
        raise _first_error(exc.failure_cases, frame, schema, file) from None


def _check_columns(frame: pd.DataFrame, schema, file) -> None:
    """Missing required columns first (naming any unknown ones found), then unknown ones."""
    names = [str(c) for c in frame.columns]
    unknown = [c for c in names if c not in schema.columns]
    missing = [n for n, c in schema.columns.items() if c.required and n not in names]
    found = f" (found unknown column(s) {', '.join(map(_show, unknown[:3]))})" if unknown else ""
    if missing:
        raise StudyError(f"required column is missing{found}", file=file, column=missing[0])
    if unknown:
        raise StudyError(
            f"unknown column (the {schema.name} columns are {', '.join(schema.columns)})",
            file=file,
            column=unknown[0],
        )


def _priority(check: str) -> int:
    if check == "not_nullable":
        return 0
    if check.startswith(("coerce_dtype(", "dtype(")):
        return 1
    return 2


def _first_error(cases: pd.DataFrame, frame: pd.DataFrame, schema, file) -> StudyError:
    """One `StudyError` for the first failure: missing columns, then by column and check."""
    missing = cases.loc[cases["check"] == "column_in_dataframe", "failure_case"]
    if len(missing):
        names = list(schema.columns)
        first = min(missing, key=names.index)
        return StudyError("required column is missing", file=file, column=first)
    order = {name: k for k, name in enumerate(schema.columns)}
    keyed = cases.assign(
        _col=cases["column"].map(order).fillna(len(order)),
        _pri=cases["check"].map(_priority),
        _pos=range(len(cases)),
    ).sort_values(["_col", "_pri", "_pos"])
    first = keyed.iloc[0]
    column, check = first["column"], first["check"]
    same = keyed[(keyed["column"] == column) & (keyed["check"] == check)]
    rows = sorted(int(i) for i in same["index"] if i is not None and not pd.isna(i))
    series = frame[column]
    if check == "not_nullable":
        return StudyError("missing value (NaN)", file=file, column=column, rows=_plus1(rows))
    if _priority(check) == 1:
        kind = _kind(schema.columns[column].dtype.type)
        rows = rows or _wrong_type_rows(series, kind)
        check = f"expected {_KIND[kind]}"
    found = f" (found {_show(series.iloc[rows[0]])})" if rows else ""
    return StudyError(f"{check}{found}", file=file, column=column, rows=_plus1(rows))


def _show(value, limit: int = 40) -> str:
    """A cell as the message shows it: strings quoted, anything cut to ``limit`` characters."""
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _plus1(positions: list[int]) -> list[int]:
    return [p + 1 for p in positions]


def _kind(dtype) -> str:
    """``"bool"``, ``"int"``, ``"float"`` or ``"str"``: the kind of a declared dtype."""
    if pd.api.types.is_bool_dtype(dtype):
        return "bool"
    if pd.api.types.is_integer_dtype(dtype):
        return "int"
    return "float" if pd.api.types.is_float_dtype(dtype) else "str"


def _wrong_type_rows(series: pd.Series, kind: str) -> list[int]:
    """Positions of the values that do not fit ``kind`` (pandera reports only the column)."""
    values = series.reset_index(drop=True)
    if kind == "bool":
        spelled = values.astype(str).str.lower().isin(["true", "false"])
        bad = ~(values.map(lambda v: isinstance(v, bool | np.bool_)).astype(bool) | spelled)
    elif kind == "str":
        bad = ~values.map(lambda v: isinstance(v, str)).astype(bool)
    else:
        numbers = pd.to_numeric(values, errors="coerce")
        bad = numbers.isna() | (numbers % 1 != 0) if kind == "int" else numbers.isna()
    return [int(i) for i in bad.to_numpy().nonzero()[0]]
