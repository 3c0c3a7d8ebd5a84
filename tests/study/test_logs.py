"""Study directories: loading, the semantic checks, and atomic writing."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pandas as pd
import pytest

from teachermodel.errors import StudyError
from teachermodel.study import logs

GOOD = Path(__file__).parents[1] / "data" / "good_study"
EXAMPLE = Path(__file__).parents[2] / "teachermodel" / "data" / "tiny_study"


@pytest.fixture
def good(tmp_path):
    return Path(shutil.copytree(GOOD, tmp_path / "study"))


def assert_same(a: logs.Study, b: logs.Study) -> None:
    pd.testing.assert_frame_equal(a.actions, b.actions)
    pd.testing.assert_frame_equal(a.presses, b.presses)
    if a.self_reports is None:
        assert b.self_reports is None
    else:
        pd.testing.assert_frame_equal(a.self_reports, b.self_reports)
    assert a.config == b.config


def test_load_good_study():
    study = logs.load(GOOD)
    assert study.path == GOOD
    assert study.participants == ("007", "12")
    assert study.config == logs.StudyConfig(
        env_id="teachermodel/CatchSphero-v0", n_actions=5, action_duration=1.2
    )
    assert study.n_actions == 5
    assert len(study.actions) == 7 and len(study.presses) == 6 and len(study.self_reports) == 2
    keys = study.actions[["participant", "session", "step"]]
    assert keys.equals(keys.sort_values(list(keys.columns), ignore_index=True))
    assert isinstance(study.actions.index, pd.RangeIndex)
    with pytest.raises(dataclasses.FrozenInstanceError):
        study.path = Path(".")  # type: ignore[misc]


def test_rows_are_sorted_and_duplicate_presses_kept(good):
    actions = good / "actions.csv"
    lines = actions.read_text().splitlines()
    actions.write_text("\n".join([lines[0], *reversed(lines[1:])]) + "\n")
    presses = good / "presses.csv"
    presses.write_text(presses.read_text() + "007,1,0.5,-1\n")
    study = logs.load(good)
    assert study.actions["step"].tolist() == [0, 1, 2, 0, 1, 0, 1]
    assert study.presses["t"].tolist()[:2] == [0.5, 0.5]
    assert study.presses["value"].tolist()[:2] == [1, -1]  # stable: file order among equal t


def test_example_study_loads():
    study = logs.load(EXAMPLE)
    assert len(study.participants) == 3
    assert study.actions.groupby("participant")["session"].nunique().tolist() == [2, 2, 2]
    assert study.n_actions == 5 and study.self_reports is not None


def test_n_actions_without_config_and_optional_files(good):
    (good / "study.toml").unlink()
    (good / "self_reports.csv").unlink()
    study = logs.load(good)
    assert study.config == logs.StudyConfig()
    assert study.self_reports is None
    assert study.n_actions == 5  # largest action index 4, plus one


def test_sha256_follows_the_bytes(good):
    first = logs.load(good).sha256
    assert logs.load(good).sha256 == first
    (good / "study.toml").unlink()
    assert logs.load(good).sha256 == first  # only the tables count
    (good / "presses.csv").write_text((good / "presses.csv").read_text() + "12,1,11.0,1\n")
    assert logs.load(good).sha256 != first


def test_optimal_is_derived_from_rank_when_absent(good):
    frame = pd.read_csv(good / "actions.csv", dtype=str).drop(columns="optimal")
    frame.to_csv(good / "actions.csv", index=False)
    study = logs.load(good)
    assert study.actions["optimal"].tolist() == (study.actions["rank"] == 1.0).tolist()


def test_parquet_loads_like_csv_and_integer_ids_become_text(good):
    expected = logs.load(good)
    for table in ["actions", "presses", "self_reports"]:
        pd.read_csv(good / f"{table}.csv", dtype={"participant": str, "session": str}).to_parquet(
            good / f"{table}.parquet"
        )
        (good / f"{table}.csv").unlink()
    assert_same(logs.load(good), expected)
    frame = pd.read_parquet(good / "presses.parquet")
    frame = frame[frame["participant"] == "12"].assign(participant=12, session=1)
    frame.to_parquet(good / "presses.parquet")
    assert logs.load(good).presses["participant"].tolist() == ["12"]


def test_unreadable_and_empty_files(good):
    (good / "presses.csv").write_text("")
    with pytest.raises(StudyError, match="presses.csv: file is empty"):
        logs.load(good)
    (good / "presses.csv").write_text("participant,session,t,value\n")
    assert logs.load(good).presses.empty
    (good / "actions.csv").write_text((good / "actions.csv").read_text().splitlines()[0] + "\n")
    with pytest.raises(StudyError, match="actions.csv: the study has no actions"):
        logs.load(good)


def test_study_dir_must_exist(tmp_path):
    with pytest.raises(StudyError, match="no such study directory"):
        logs.load(tmp_path / "nope")


def test_study_toml_errors(good):
    (good / "study.toml").write_text("n_actions = [\n")
    with pytest.raises(StudyError, match="study.toml: not valid TOML"):
        logs.load(good)
    (good / "study.toml").write_text("\n\naction_duration = -1.0\n")
    with pytest.raises(StudyError, match=r"key 'action_duration', line 3: .*greater than 0"):
        logs.load(good)
    (good / "study.toml").write_text("[task]\nenv_id = 'x'\n")
    with pytest.raises(StudyError, match="key 'task'.*unknown key"):
        logs.load(good)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_write_then_load_round_trips(tmp_path, fmt):
    study = logs.load(GOOD)
    out = logs.write(
        tmp_path / "copy",
        study.actions,
        study.presses,
        study.self_reports,
        study.config,
        format=fmt,
    )
    assert out == tmp_path / "copy"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"actions.{fmt}", f"presses.{fmt}", f"self_reports.{fmt}", "study.toml"]
    )
    assert_same(logs.load(out), study)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy"]  # no temporary left


def test_write_sorts_rows_and_skips_empty_config(tmp_path):
    study = logs.load(GOOD)
    shuffled = study.actions.sample(frac=1.0, random_state=1)
    out = logs.write(tmp_path / "s", shuffled, study.presses.iloc[::-1])
    assert "study.toml" not in {p.name for p in out.iterdir()}
    written = pd.read_csv(out / "actions.csv", dtype={"participant": str, "session": str})
    assert written["step"].tolist() == study.actions["step"].tolist()


def test_write_refuses_a_non_empty_directory_unless_told(tmp_path):
    study = logs.load(GOOD)
    (tmp_path / "empty").mkdir()
    logs.write(tmp_path / "empty", study.actions, study.presses)  # an empty one is replaced
    with pytest.raises(StudyError, match="not empty"):
        logs.write(tmp_path / "empty", study.actions, study.presses)
    logs.write(tmp_path / "empty", study.actions.iloc[:3], study.presses.iloc[:3], overwrite=True)
    assert len(logs.load(tmp_path / "empty").actions) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(StudyError, match="not a directory"):
        logs.write(tmp_path / "file", study.actions, study.presses)


def test_write_validates_and_leaves_nothing_on_bad_tables(tmp_path):
    study = logs.load(GOOD)
    bad = study.presses.assign(value=2)
    with pytest.raises(StudyError, match=r"presses.csv, column 'value', rows 1, 2"):
        logs.write(tmp_path / "s", study.actions, bad)
    assert list(tmp_path.iterdir()) == []
