"""The table schemas: types, NaN, ranges, and the one error naming file, column and rows."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest

from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.study.schema import SCHEMAS, validate

ACTIONS = """participant,session,step,state,action,t_start,duration,rank,optimal
007,01,0,3,2,0,1.2,1.0,True
007,01,1,4,0,2,1.2,0.25,False
"""
PRESSES = "participant,session,t,value\n007,01,0.5,1\n007,01,2.5,-1\n"
REPORTS = "participant,frequency,delay,strictness,bias,accuracy\n007,0.5,,1,0.5,\n"


def read(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text), dtype={"participant": str, "session": str})


def error(text: str, table: str = "actions") -> str:
    with pytest.raises(StudyError) as caught:
        validate(read(text), table, f"{table}.csv")
    return str(caught.value)


def test_tables_and_attribute_names():
    assert set(SCHEMAS) == {"actions", "presses", "self_reports"}
    assert list(SCHEMAS["self_reports"].columns) == ["participant", *ATTRIBUTES]


def test_valid_tables_get_declared_dtypes_and_ids_stay_text():
    actions = validate(read(ACTIONS), "actions", "actions.csv")
    assert actions["participant"].tolist() == ["007", "007"]
    assert actions["session"].tolist() == ["01", "01"]
    assert actions["t_start"].dtype == np.float64  # written as integers, lossless
    assert actions["step"].dtype == np.int64 and actions["optimal"].dtype == bool
    presses = validate(read(PRESSES), "presses", "presses.csv")
    assert presses["value"].tolist() == [1, -1]


def test_whole_floats_in_an_integer_column_are_integers():
    out = validate(read(ACTIONS.replace(",1,4,", ",1.0,4,")), "actions", "actions.csv")
    assert out["step"].dtype == np.int64 and out["step"].tolist() == [0, 1]


def test_self_report_attributes_may_be_missing():
    out = validate(read(REPORTS), "self_reports", "self_reports.csv")
    assert np.isnan(out.loc[0, "delay"]) and np.isnan(out.loc[0, "accuracy"])


def test_self_report_participant_may_not_be_missing():
    message = error(REPORTS.replace("007,", ","), "self_reports")
    assert message == "self_reports.csv, column 'participant', row 1: missing value (NaN)"


def test_header_only_table_is_valid_and_typed():
    out = validate(read("participant,session,t,value\n"), "presses", "presses.csv")
    assert out.empty and out["t"].dtype == np.float64 and out["value"].dtype == np.int64


def test_first_missing_column_in_schema_order():
    text = "participant,session,step,t_start\n1,1,0,0.0\n"
    assert error(text) == "actions.csv, column 'state': required column is missing"


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (",1,4,", ",1.5,4,", "column 'step', row 2: expected an integer (found 1.5)"),
        (",1,4,", ",one,4,", "column 'step', row 2: expected an integer (found 'one')"),
        (",2,1.2", ",x,1.2", "column 't_start', row 2: expected a number (found 'x')"),
        ("False", "no", "column 'optimal', row 2: expected True or False (found 'no')"),
        ("False", "", "column 'optimal', row 2: missing value (NaN)"),
        ("0.25", "", "column 'rank', row 2: missing value (NaN)"),
        ("0.25", "-0.1", "column 'rank', row 2: must lie in [0, 1] (found -0.1)"),
        (",2,1.2,", ",inf,1.2,", "column 't_start', row 2: must be finite (found inf)"),
        (",1.2,0.25", ",-1,0.25", "column 'duration', row 2: must be > 0 seconds (found -1.0)"),
        (",4,0,", ",4,-1,", "column 'action', row 2: must be >= 0 (found -1)"),
    ],
)
def test_bad_actions(old, new, expected):
    assert error(ACTIONS.replace(old, new, 1)) == f"actions.csv, {expected}"


def test_nan_is_reported_before_range_and_columns_in_schema_order():
    text = ACTIONS.replace("0.25", "7").replace(",1,4,", ",,4,")
    assert error(text) == "actions.csv, column 'step', row 2: missing value (NaN)"


def test_many_offending_rows_are_listed_briefly():
    rows = "".join(f"p,s,{k}.0,{v}\n" for k, v in enumerate([2, 1, 0, 0, 3, 0, 0, 5, 1]))
    message = error("participant,session,t,value\n" + rows, "presses")
    assert message == (
        "presses.csv, column 'value', rows 1, 3, 4, 5, 6 (and 2 more): must be -1 or +1 (found 2)"
    )


def test_delay_report_must_be_non_negative():
    message = error(REPORTS.replace(",,1,", ",-2,1,"), "self_reports")
    assert "column 'delay', row 1: must be >= 0 seconds" in message
