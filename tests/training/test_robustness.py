"""Robustness runs: teachers drawn from the shared tiny fit, tidy tables, resume, the report,
what explains failure, and the command line (bad input: exit 2, nothing written)."""

from __future__ import annotations

import shutil

import fitted
import numpy as np
import pandas as pd
import pytest
from pngs import assert_png

from teachermodel import envs
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.plots import report
from teachermodel.training import batches, outcomes, robustness

CATCH = envs.CATCH_SPHERO_ID
PLAN = dict(
    env_id=CATCH,
    teachers=10,
    episodes=16,
    rules=("shaping", "biasing"),
    seed=3,
    batch=4,
    baselines=3,
    curves=2,
)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def done(tiny, tmp_path_factory):
    """One small run shared by the tests: (out folder, paths, plan)."""
    out = tmp_path_factory.mktemp("robustness")
    plan = robustness.Plan(**PLAN)
    outcome = robustness.train_population(tiny.tree, plan, out, progress=False)
    return out, report.write(out, plan, outcome), plan


def test_tables_have_one_row_per_teacher_and_rule_and_record_the_seeds(done, tiny):
    out, paths, plan = done
    table = pd.read_parquet(paths["teachers"])
    assert tuple(table.columns) == batches.OUTCOME_COLUMNS
    assert len(table) == 20 and list(table["rule"].unique()) == ["shaping", "biasing"]
    seeds = robustness.run_seeds(3, 0, 10)
    for _, part in table.groupby("rule"):
        assert part["teacher"].tolist() == list(range(10))
        assert (part["seed"].to_numpy() == seeds).all()  # same run seeds for every rule
    drawn = robustness.draw_teachers(tiny.tree, 10, 3, n_actions=5)
    assert table["name"].tolist()[:10] == [t.name for t in drawn]
    assert np.allclose(table["delay"].to_numpy()[:10], [t.attributes.delay for t in drawn])
    assert (table["participant"] == "new").all()
    refs = pd.read_parquet(paths["references"])
    assert tuple(refs.columns) == batches.BASELINE_COLUMNS
    assert sorted(zip(refs["condition"], refs["rule"], strict=True)) == sorted(
        [("none", "shaping")] * 3 + [("perfect", "shaping")] * 3 + [("perfect", "biasing")] * 3
    )
    level = outcomes.failure_level(refs)
    assert (table["failed"] == (table["final"] < level)).all()
    reached = table["episodes_to_level"].dropna()
    assert ((reached >= plan.window) & (reached <= plan.episodes)).all()
    curves = pd.read_parquet(paths["curves"])
    assert tuple(curves.columns) == batches.POPULATION_CURVE_COLUMNS
    kept = curves[curves["condition"] == "teacher"]
    assert sorted(kept["teacher"].unique()) == [0, 1] and len(kept) == 2 * 2 * 16
    first = kept[(kept["rule"] == "shaping") & (kept["teacher"] == 0)]["return"].to_numpy()
    auc = table[(table["rule"] == "shaping") & (table["teacher"] == 0)]["auc"].item()
    assert first.mean() == pytest.approx(auc)
    assert not list(out.rglob("*.tmp*"))


def test_report_and_figures(done):
    out, paths, _ = done
    text = (out / "report.md").read_text()
    assert "**Failed**" in text and "| shaping | 10 |" in text and "| biasing | 10 |" in text
    for name in ("outcomes.png", "curves.png", "attributes.png", "failure.png"):
        assert_png(paths[name])
    assert set(pd.read_csv(paths["bins"])["attribute"]) == set(ATTRIBUTES)


def test_the_aware_rule_believes_in_the_population_mean_when_asked(tiny, tmp_path):
    from teachermodel.training import aware, engine
    from teachermodel.training.qtamer import QTamerConfig

    plan = robustness.Plan(CATCH, 3, 8, ("aware",), seed=2, baselines=2, curves=0, belief="mean")
    table = robustness.train_population(tiny.tree, plan, tmp_path, progress=False).teachers
    mean = aware.population_mean(
        robustness.draw_teachers(tiny.tree, robustness.BLOCK, 2, n_actions=5)
    )
    assert mean.name == "population-mean" and 0 < mean.attributes.frequency < 1
    teachers = robustness.draw_teachers(tiny.tree, 3, 2, n_actions=5)
    runs = engine.train(
        engine.task(CATCH),
        teachers,
        table["seed"].tolist(),
        8,
        QTamerConfig(rule="aware", belief=mean),
    )
    np.testing.assert_array_equal(table["auc"].to_numpy(), runs.returns.mean(axis=1))
    with pytest.raises(StudyError, match="belief"):
        robustness.Plan(CATCH, 3, 8, ("aware",), belief="posterior")


def test_teachers_are_seeded_and_do_not_depend_on_how_many_are_drawn(tiny):
    few = robustness.draw_teachers(tiny.tree, 3, 1, n_actions=5)
    assert few == robustness.draw_teachers(tiny.tree, 5, 1, n_actions=5)[:3]
    assert few != robustness.draw_teachers(tiny.tree, 3, 2, n_actions=5)
    fitted_ = robustness.draw_teachers(tiny.tree, 6, 1, participants=True, n_actions=5)
    ids = [str(p) for p in tiny.tree["posterior"]["participant"].values]
    assert [t.name.split("@")[0] for t in fitted_] == (ids * 2)[:6]


def test_resume_trains_only_the_missing_batches_and_gives_the_same_tables(done, tiny, tmp_path):
    out, paths, plan = done
    copy = tmp_path / "again"
    shutil.copytree(out, copy)
    chunk = sorted((copy / "runs").glob("biasing__batch00001*.parquet"))
    assert len(chunk) == 2  # the batch and its curves
    for path in chunk:
        path.unlink()
    trained = []

    def counting(task, batch):
        trained.append((batch.condition, batch.rule, batch.start))
        return batches.train_batch(task, batch)

    again = robustness.train_population(
        tiny.tree, plan, copy, resume=True, progress=False, batch_fn=counting
    )
    assert trained == [("teacher", "biasing", 4)]
    for field, name in (
        ("teachers", "teachers"),
        ("baselines", "references"),
        ("curves", "curves"),
    ):  # the baselines' file keeps its old name
        pd.testing.assert_frame_equal(getattr(again, field), pd.read_parquet(paths[name]))


def test_measure_on_known_curves():
    returns = np.array([[0.0, 1, 2, 3, 4, 5], [5.0, 5, 5, -5, -5, -5]])
    auc, final, first = outcomes.measure(returns, level=2.5, window=2)
    assert auc.tolist() == [2.5, 0.0] and final.tolist() == [4.5, -5.0]
    assert first[0] == 4 and first[1] == 2  # averages of episodes 3-4, and 1-2


def test_explain_finds_the_attribute_that_drives_failure():
    rng = np.random.default_rng(0)
    n = 400
    table = pd.DataFrame({a: rng.uniform(size=n) for a in ATTRIBUTES})
    table["rule"] = "shaping"
    table["failed"] = rng.uniform(size=n) < 1 / (1 + np.exp(-8 * (table["delay"] - 0.5)))
    coefficients, notes = outcomes.explain(table)
    assert not notes
    top = coefficients.loc[coefficients["coef"].abs().idxmax()]
    assert top["attribute"] == "delay" and top["lo"] > 0
    none, notes = outcomes.explain(table.assign(failed=False))
    assert none.empty and notes == ["shaping: no run failed; nothing to explain"]


def test_plan_rejects_bad_settings():
    with pytest.raises(StudyError, match="--rule"):
        robustness.Plan(CATCH, 3, 5, rules=("shaping", "shaping"))
    with pytest.raises(StudyError, match="--teachers"):
        robustness.Plan(CATCH, 0, 5)


def test_cli_resumes_prints_the_share_that_fails_and_the_paths(cli, done, tiny, tmp_path):
    out, paths, plan = done
    copy = tmp_path / "cli"
    shutil.copytree(out, copy)
    code, stdout, err = cli(
        "robustness",
        tiny.path,
        "--teachers",
        10,
        "--episodes",
        16,
        "--env",
        CATCH,
        "--rule",
        "shaping,biasing",
        "--seed",
        3,
        "--batch",
        4,
        "--references",
        3,
        "--curves",
        2,
        "--out",
        copy,
        "--resume",
        "--no-cache",
    )
    assert code == 0, err
    assert "shaping: " in stdout and "teachers fail" in stdout
    assert str(copy / "report.md") in stdout
    pd.testing.assert_frame_equal(
        pd.read_parquet(copy / "teachers.parquet"), pd.read_parquet(paths["teachers"])
    )


@pytest.mark.parametrize("case", ["rule", "file", "env", "episodes"])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(cli, tiny, tmp_path, case):
    args = {
        "rule": [tiny.path, "--rule", "shaping,nope"],
        "file": [tiny.study.path / "actions.csv"],
        "env": [tiny.path, "--env", "NoSuchEnv-v9"],
        "episodes": [tiny.path, "--episodes", 0],
    }[case]
    out = tmp_path / "out"
    code, stdout, err = cli("robustness", *args, "--teachers", 2, "--out", out)
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert not out.exists()
    if case == "file":
        assert "actions.csv" in err


def test_compilation_cache_folder(monkeypatch, tmp_path):
    from teachermodel import runtime

    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "a"))
    assert runtime.default_cache_path() == tmp_path / "a"
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert runtime.default_cache_path() == tmp_path / "xdg" / "teachermodel" / "jax"


def test_bucketed_credit_widths_give_the_runs_of_one_engine_call(tiny):
    from teachermodel.training import engine
    from teachermodel.training.engine.batch import train_by_width
    from teachermodel.training.qtamer import QTamerConfig, credit_weights
    from teachermodel.training.wrappers import STEP_SECONDS

    teachers = robustness.draw_teachers(tiny.tree, 4, 3, n_actions=5)  # the shared run's
    teachers[1] = teachers[1].replace(delay=4.0, delay_shape=0.4)  # surely another bucket
    widths = {credit_weights(QTamerConfig(), t, STEP_SECONDS).size for t in teachers}
    assert len({1 << max(w - 1, 1).bit_length() for w in widths}) > 1  # several buckets
    task = engine.task(CATCH)
    seeds = [int(s) for s in robustness.run_seeds(3, 0, 4)]
    one = engine.train(task, teachers, seeds, 16, QTamerConfig())
    split = train_by_width(task, teachers, seeds, 16, QTamerConfig())
    for field in ("returns", "steps", "presses"):
        assert np.array_equal(getattr(one, field), getattr(split, field))


def test_progress_prints_plain_lines_off_a_terminal():
    import io

    from teachermodel.training.progress import TrainingProgress

    stream = io.StringIO()
    with TrainingProgress(True, 4, "Taxi", stream=stream) as bar:
        for _ in range(4):
            bar.advance(1, 1000)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4 and lines[-1].startswith("Taxi: 4/4 runs")
    assert "agent-steps/s" in lines[0] and "left" in lines[0]
