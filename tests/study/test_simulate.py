"""``teachermodel.study.simulate`` and ``teachermodel.study.population``: the synthetic §5 study."""

from __future__ import annotations

import math
import re
import tomllib
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from teachermodel.errors import StudyError
from teachermodel.feedback import PERFECT_TEACHER
from teachermodel.study import logs, simulate
from teachermodel.study.extract import ExtractionWarning, extract
from teachermodel.study.population import (
    POPULATION_FILE,
    TRUTH_COLUMNS,
    Population,
    load_population,
)

TABLES = ("actions", "presses", "self_reports", "truth")


@pytest.fixture(scope="module")
def population():
    return load_population()


@pytest.fixture(scope="module")
def small(population):
    return simulate.simulate_study(4, 11, population)


@pytest.fixture(scope="module")
def bundled():
    return logs.load(simulate.bundled_study_path())


@pytest.fixture(scope="module")
def bundled_extract(bundled):
    return extract(bundled)  # no warning: every participant has +1s, −1s and delays


def perfect_attributes(n: int) -> pd.DataFrame:
    row = {**PERFECT_TEACHER._asdict(), "kappa": math.inf, "delay_shape": 0.4}
    return pd.DataFrame([row] * n)


def with_design(population, **changes):
    return population.model_copy(update={"design": population.design.model_copy(update=changes)})


def as_study(sim, config=None) -> logs.Study:
    return logs.Study(
        sim.actions, sim.presses, sim.self_reports, config or logs.StudyConfig(), None, ""
    )


def assert_same(a, b):
    for name in TABLES:
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name), check_exact=True)


# ---- reproducibility --------------------------------------------------------------------


def test_same_seed_gives_identical_tables(small, population):
    assert_same(small, simulate.simulate_study(4, 11, population))


def test_another_seed_gives_other_tables(small, population):
    other = simulate.simulate_study(4, 12, population)
    assert not other.presses.equals(small.presses)
    assert not other.truth.equals(small.truth)


def test_the_first_participants_do_not_depend_on_how_many_follow(small, population):
    fewer = simulate.simulate_study(2, 11, population)
    for name in TABLES:
        frame = getattr(small, name)
        head = frame[frame["participant"].isin(["P01", "P02"])].reset_index(drop=True)
        pd.testing.assert_frame_equal(getattr(fewer, name), head, check_exact=True)


def test_explicit_attributes_keep_the_robot_and_the_press_noise(small, population):
    again = simulate.simulate_study(4, 11, population, attributes=small.truth)
    assert_same(again, small)


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_seed_is_refused(seed, population):
    with pytest.raises(ValueError, match="seed"):
        simulate.simulate_study(2, seed, population)


def test_bad_explicit_attributes_are_refused(population):
    bad = perfect_attributes(2).assign(frequency=[1.0, 1.5])
    with pytest.raises(ValueError, match="ranges"):
        simulate.simulate_study(2, 0, population, attributes=bad)
    with pytest.raises(ValueError, match="rows"):
        simulate.simulate_study(3, 0, population, attributes=perfect_attributes(2))


# ---- the study's shape (§5) -------------------------------------------------------------


def test_design_follows_section_5(small, population):
    design, actions = population.design, small.actions
    assert list(actions.columns) == [
        "participant",
        "session",
        "step",
        "state",
        "action",
        "t_start",
        "duration",
        "rank",
        "optimal",
    ]
    sessions = actions.groupby("participant")["session"].unique()
    assert list(sessions.index) == ["P01", "P02", "P03", "P04"]
    assert list(sessions["P03"]) == [f"P03-T{k:02d}" for k in range(1, 11)]
    lengths = actions.groupby("session").size()
    assert lengths.max() <= 40 and lengths.min() >= design.min_steps
    # each participant sees each of the 5 trajectories twice (as a multiset of lengths)
    per_participant = lengths.groupby(lambda s: s[:3]).apply(sorted)
    assert per_participant.map(tuple).nunique() == 1
    assert len(set(per_participant.iloc[0])) <= 5
    expected = np.where(actions["action"] == 0, design.catch_duration, design.action_duration)
    np.testing.assert_array_equal(actions["duration"], expected)
    nxt = actions.groupby("session")["t_start"].shift(-1)
    gap = (nxt - actions["t_start"] - actions["duration"]).dropna()
    np.testing.assert_allclose(gap, design.gap)
    assert (gap > 0).all()
    assert (actions.groupby("session")["t_start"].first() == 0).all()


def test_the_robot_is_partly_trained(small):
    ranks = small.actions["rank"]
    assert set(np.round(ranks.unique() * 4)) >= {0, 2, 3, 4}
    assert 0.25 < small.actions["optimal"].mean() < 0.85


def test_presses_come_from_the_sampler_with_the_true_attributes(small):
    presses = small.presses
    assert set(presses["value"].unique()) <= {-1, 1}
    # at most one press per action: the §4b process without strays
    counts = presses.groupby("session").size()
    lengths = small.actions.groupby("session").size()
    assert (counts <= lengths.reindex(counts.index)).all()
    start = small.actions.groupby("session")["t_start"].min()
    assert (presses["t"].to_numpy() > start.reindex(presses["session"]).to_numpy()).all()


def test_truth_and_self_reports_have_one_row_per_participant(small):
    assert list(small.truth.columns) == list(TRUTH_COLUMNS)
    assert list(small.truth["participant"]) == ["P01", "P02", "P03", "P04"]
    assert list(small.self_reports["participant"]) == ["P01", "P02", "P03", "P04"]
    reports = small.self_reports
    for name in ("frequency", "strictness", "bias", "accuracy"):
        assert reports[name].between(0, 1).all()
    assert reports["delay"].between(0, 3).all()


# ---- writing and loading ----------------------------------------------------------------


def test_written_study_loads_and_validates(small, population, tmp_path):
    out = simulate.write_study(tmp_path / "study", small, seed=11, population=population)
    assert sorted(p.name for p in out.iterdir()) == [
        "actions.csv",
        "presses.csv",
        "self_reports.csv",
        "simulation.toml",
        "study.toml",
        "truth.csv",
    ]
    study = logs.load(out)  # truth.csv and simulation.toml are not study files: ignored
    assert study.config == logs.StudyConfig(
        env_id="teachermodel/CatchSphero-v0", n_actions=5, action_duration=1.2
    )
    for name in ("actions", "presses", "self_reports"):
        pd.testing.assert_frame_equal(
            getattr(study, name), getattr(small, name), check_exact=False, rtol=1e-15
        )
    pd.testing.assert_frame_equal(
        pd.read_csv(out / "truth.csv", dtype={"participant": str}),
        small.truth,
        check_exact=False,
        rtol=1e-15,
    )
    recorded = tomllib.loads((out / "simulation.toml").read_text())
    assert recorded["seed"] == 11 and recorded["participants"] == 4
    assert Population.model_validate(recorded["population"]) == population


def test_write_refuses_a_non_empty_directory_unless_overwrite(small, tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(StudyError, match="not empty"):
        simulate.write_study(out, small, seed=11)
    assert (out / "notes.txt").exists()
    simulate.write_study(out, small, seed=11, overwrite=True)
    assert not (out / "notes.txt").exists() and (out / "truth.csv").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["study"]  # no staging left behind


# ---- the perfect teacher (§4b boundary values) ------------------------------------------


def test_perfect_teacher_gives_its_values_when_windows_do_not_overlap(population):
    # A pause over 1 s keeps every §4.2 window [t_i, t_i + d_i + 1 s] free of the next
    # action's start, so each window holds exactly the perfect teacher's own press.
    design = with_design(population, gap=1.05)
    sim = simulate.simulate_study(3, 5, design, attributes=perfect_attributes(3))
    actions = sim.actions
    assert len(sim.presses) == len(actions)  # one press per action, at its start exactly
    pd.testing.assert_series_equal(
        sim.presses.sort_values(["participant", "session", "t"])["t"].reset_index(drop=True),
        actions["t_start"].reset_index(drop=True),
        check_names=False,
    )
    with pytest.warns(ExtractionWarning, match="at or before the first action"):
        table = extract(as_study(sim))
    np.testing.assert_array_equal(table["frequency"], 1.0)
    np.testing.assert_array_equal(table["accuracy"], 1.0)
    np.testing.assert_array_equal(table["bias"], 0.5)
    # §4.2 strictness of the perfect teacher: 1/2 (1 + mean(1 − r) over the non-optimal actions)
    for who, mine in actions.groupby("participant"):
        worse = mine.loc[~mine["optimal"], "rank"]
        strictness = table.set_index("participant").loc[who, "strictness"]
        assert strictness == pytest.approx(0.5 * (1 + (1 - worse).mean()), abs=1e-12)
        # a press at t_i exactly is timed from the action before (t_k < τ strictly)
        onset = mine.groupby("session")["t_start"].diff().dropna()
        assert table.set_index("participant").loc[who, "delay"] == pytest.approx(onset.mean())


def test_perfect_teacher_under_the_study_timing_ties_where_labels_change(population):
    # With the study's 0.1 s pause the window of action i also holds the press of action
    # i + 1 (at t_{i+1} ≤ t_i + d_i + 1 s < t_{i+2}), so the majority vote ties to 0 where
    # the perfect teacher's labels of i and i + 1 differ: §4.2 frequency and accuracy fall below 1.
    sim = simulate.simulate_study(2, 5, population, attributes=perfect_attributes(2))
    actions = sim.actions
    t, d = actions["t_start"], actions["duration"]
    by = actions.groupby("session")["t_start"]
    assert (by.shift(-1).dropna() <= (t + d + 1).loc[by.shift(-1).notna()]).all()
    assert (by.shift(-2).dropna() > (t + d + 1).loc[by.shift(-2).notna()]).all()
    label = np.where(actions["optimal"], 1, -1)
    following = actions.assign(label=label).groupby("session")["label"].shift(-1)
    ties = (following.notna() & (following != label)).groupby(actions["participant"]).mean()
    with pytest.warns(ExtractionWarning):
        table = extract(as_study(sim)).set_index("participant")
    np.testing.assert_allclose(table["frequency"], 1 - ties, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table["accuracy"], 1 - ties, rtol=0, atol=1e-12)
    assert (table["frequency"] < 1).all()


# ---- the bundled study ------------------------------------------------------------------


def test_bundled_study_equals_a_fresh_simulation(bundled):
    fresh = simulate.simulate_study(22, 0)
    path = simulate.bundled_study_path()
    for name in ("actions", "presses", "self_reports"):
        pd.testing.assert_frame_equal(
            getattr(bundled, name), getattr(fresh, name), check_exact=False, rtol=1e-12
        )
    truth = pd.read_csv(path / "truth.csv", dtype={"participant": str})
    pd.testing.assert_frame_equal(truth, fresh.truth, check_exact=False, rtol=1e-12)
    recorded = tomllib.loads((path / "simulation.toml").read_text())
    assert (recorded["seed"], recorded["participants"]) == (0, 22)
    assert Population.model_validate(recorded["population"]) == load_population()
    assert bundled.config.n_actions == 5 and bundled.config.action_duration == 1.2


def test_bundled_study_extracts_like_section_6_2_1(bundled, bundled_extract):
    table = bundled_extract
    assert len(table) == 22
    truth = pd.read_csv(simulate.bundled_study_path() / "truth.csv")
    # "51% of participants did not give feedback to every action": true F < 1 for about
    # half.  §4.2's majority vote over overlapping windows ties whenever the next action's
    # press has the other sign, so the *extracted* frequency is below 1 for everyone with at
    # most one press per action (see the perfect teacher's test above); it stays well above 0.5.
    assert 0.3 <= (truth["frequency"] < 1).mean() <= 0.7
    assert table["frequency"].between(0.55, 0.95).all()
    # "None of the participants had zero delay"
    assert table["delay"].min() > 0.3
    # "a notable concentration in the 50%-70% strictness range"
    assert table["strictness"].between(0.5, 0.7).mean() >= 0.6
    # "90% of participants displayed a slight positive bias"
    assert (table["bias"] > 0.5).mean() >= 0.85
    assert table["bias"].between(0.4, 0.7).all()
    # accuracy below the perfect teacher's
    assert (table["accuracy"] < 0.9).all()


def test_bundled_self_reports_look_like_section_6_2_2(bundled):
    reports = bundled.self_reports
    truth = pd.read_csv(simulate.bundled_study_path() / "truth.csv")
    assert (reports["frequency"] == 1).mean() >= 0.5  # §6.2.2: 13 of 22 at the slider's end
    assert (reports["delay"] <= 0.01).sum() >= 4  # 7 of 22 at ≤ 0.01 s
    assert (reports["accuracy"] >= 0.99).sum() >= 4  # 8 of 22 at ≥ 0.99
    rho, _ = spearmanr(reports["bias"], truth["bias"])
    assert rho > 0.5  # people know their bias
    low = reports["strictness"].between(0.45, 0.65)
    high = reports["strictness"].between(0.65, 0.85)
    assert (low | high).all() and low.sum() >= 4 and high.sum() >= 4  # two modes


# ---- the population file and the CLI ----------------------------------------------------


def test_population_file_errors_name_the_key(tmp_path):
    text = POPULATION_FILE.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("trials = 10", "trails = 10"))
    with pytest.raises(StudyError, match="bad.toml.*design.trails"):
        load_population(bad)
    bad.write_text(re.sub(r"^weight = 0\.5\b", "weight = 0.4", text, count=1, flags=re.M))
    with pytest.raises(StudyError, match="weights sum"):
        load_population(bad)
    with pytest.raises(StudyError, match="no such population file"):
        load_population(tmp_path / "missing.toml")


def test_cli_writes_the_study_and_prints_its_path(cli, tmp_path, small):
    out = tmp_path / "study"
    code, stdout, stderr = cli("simulate-study", out, "--participants", 4, "--seed", 11)
    assert (code, stderr) == (0, "")
    assert stdout.strip() == str(out)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        study = logs.load(out)
    pd.testing.assert_frame_equal(study.presses, small.presses, check_exact=False, rtol=1e-15)
    code, _, stderr = cli("simulate-study", out, "--participants", 2, "--seed", 1)
    assert code == 2 and stderr.startswith("error: ") and "--overwrite" in stderr
    code, _, _ = cli("simulate-study", out, "--participants", 2, "--seed", 1, "--overwrite")
    assert code == 0 and logs.load(out).participants == ("P01", "P02")


def test_cli_bad_input_exits_2(cli, tmp_path):
    code, _, stderr = cli(
        "simulate-study", tmp_path / "a", "--seed", 0, "--population", tmp_path / "none.toml"
    )
    assert code == 2 and "no such population file" in stderr
    code, _, stderr = cli("simulate-study", tmp_path / "b", "--participants", 0, "--seed", 0)
    assert code == 2 and stderr.startswith("error: ")
    code, _, stderr = cli("simulate-study", tmp_path / "c")
    assert code == 2 and "--seed" in stderr
    assert not any(tmp_path.iterdir())
