"""Sweeps: resumable runs, tidy curves, posterior teachers per run, summaries, figures, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from teachermodel import envs, plots
from teachermodel.errors import StudyError
from teachermodel.training import conditions, engine, sweep
from teachermodel.training.curves import moving_average, summarize

CATCH = envs.CATCH_SPHERO_ID


def small_sweep(episodes=4):
    grid = conditions.attribute_sweep(conditions.teacher("perfect", 5), "delay", [1.8])
    return sweep.Sweep(CATCH, grid, seeds=(0, 1), episodes=episodes)


def test_run_writes_tidy_curves_and_resume_trains_only_missing_runs(tmp_path):
    sw = small_sweep()
    path = sweep.train_conditions(sw, tmp_path, progress=False)
    curves = pd.read_parquet(path)
    assert tuple(curves.columns) == sweep.CURVE_COLUMNS
    assert len(curves) == 3 * 2 * 4
    assert set(curves["condition"]) == {"perfect", "none", "delay=1.8"}
    row = curves[curves["condition"] == "delay=1.8"].iloc[0]
    assert row["attribute"] == "delay" and row["value"] == 1.8
    assert curves.loc[curves["condition"] == "none", "attribute"].isna().all()
    assert (curves.loc[curves["condition"] == "none", "presses"] == 0).all()
    assert curves.loc[curves["condition"] == "none", "teacher"].isna().all()
    assert (curves.loc[curves["condition"] == "perfect", "teacher"] == "perfect").all()
    assert (
        curves.loc[curves["condition"] == "perfect", "presses"]
        == curves.loc[curves["condition"] == "perfect", "steps"]
    ).all()
    chunks = sorted((tmp_path / "runs").glob("*.parquet"))
    assert len(chunks) == 6 and not list(tmp_path.rglob("*.tmp*"))
    # the resume key covers the engine's random stream: runs of another stream are retrained
    assert json.loads((tmp_path / "sweep.json").read_text())["stream"] == engine.STREAM

    chunks[0].unlink()
    trained = []
    again = sweep.train_conditions(
        sw, tmp_path, resume=True, progress=False, on_run=lambda c, s: trained.append((c.name, s))
    )
    assert len(trained) == 1
    pd.testing.assert_frame_equal(pd.read_parquet(again), curves)  # same seeds, same runs
    trained.clear()
    sweep.train_conditions(
        sw, tmp_path, resume=True, progress=False, on_run=lambda c, s: trained.append(s)
    )
    assert trained == []  # all finished: nothing to train


def test_an_interrupted_sweep_keeps_its_finished_runs_and_the_old_curves(tmp_path):
    sw = small_sweep()
    old = pd.read_parquet(sweep.train_conditions(sw, tmp_path, progress=False))
    for chunk in (tmp_path / "runs").glob("*.parquet"):
        chunk.unlink()

    def crash(condition, seed):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.train_conditions(sw, tmp_path, progress=False, on_run=crash)
    assert len(list((tmp_path / "runs").glob("*.parquet"))) == 1  # stored before the crash
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "curves.parquet"), old)
    assert not list(tmp_path.rglob("*.tmp*"))
    done = []
    sweep.train_conditions(
        sw, tmp_path, resume=True, progress=False, on_run=lambda c, s: done.append(s)
    )
    assert len(done) == 5


def test_another_sweep_in_the_same_directory_does_not_reuse_runs(tmp_path):
    sweep.train_conditions(small_sweep(episodes=4), tmp_path, progress=False)
    trained = []
    curves = sweep.train_conditions(
        small_sweep(episodes=5),
        tmp_path,
        resume=True,
        progress=False,
        on_run=lambda c, s: trained.append(s),
    )
    assert len(trained) == 6 and len(pd.read_parquet(curves)) == 3 * 2 * 5


def test_reference_engine_writes_the_same_curves_format(tmp_path):
    grid = conditions.attribute_sweep(conditions.teacher("perfect", 5), "bias", [1.0])
    sw = sweep.Sweep(CATCH, grid, seeds=(0,), episodes=3)
    curves = pd.read_parquet(
        sweep.train_conditions(sw, tmp_path, engine="reference", progress=False)
    )
    assert tuple(curves.columns) == sweep.CURVE_COLUMNS and len(curves) == 9


def synthetic_curves():
    rows = []
    for seed in (0, 1):
        for episode in range(300):
            rows.append(("perfect", None, np.nan, seed, episode, min(episode, 100) - 50.0))
            rows.append(("none", None, np.nan, seed, episode, -50.0))
            rows.append(("bias=1", "bias", 1.0, seed, episode, 10.0 * seed))
    curves = pd.DataFrame(
        rows, columns=["condition", "attribute", "value", "seed", "episode", "return"]
    )
    return curves.assign(steps=1, presses=1)


def test_moving_average_and_summary():
    curves = synthetic_curves()
    avg = moving_average(curves, window=100)
    perfect = avg[(avg["condition"] == "perfect") & (avg["seed"] == 0)]["average"].to_numpy()
    ret = np.minimum(np.arange(300), 100) - 50.0
    expected = [ret[max(0, i - 99) : i + 1].mean() for i in range(300)]
    np.testing.assert_allclose(perfect, expected)
    table = summarize(curves, level=0.0, window=100).set_index("condition")
    assert table.loc["none", "reached"] == 0 and np.isnan(table.loc["none", "to_level_mean"])
    assert table.loc["perfect", "final_mean"] == 50.0 and table.loc["perfect", "reached"] == 2
    assert table.loc["perfect", "to_level_mean"] == float(np.argmax(np.array(expected) >= 0) + 1)
    assert table.loc["bias=1", "auc_mean"] == 5.0 and table.loc["bias=1", "auc_sd"] == (
        pytest.approx(np.std([0.0, 10.0], ddof=1))
    )
    assert table.loc["bias=1", "attribute"] == "bias"


def test_learning_curves_png_with_panels_or_one_panel(tmp_path):
    curves = synthetic_curves()
    panels = plots.learning_curves(curves, tmp_path / "panels.png", window=10)
    single = plots.learning_curves(curves[curves["attribute"].isna()], tmp_path / "one.png")
    for path in (panels, single):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.tmp*"))


# ---- CLI ----------------------------------------------------------------------------------


def test_cli_train_writes_curves_and_png(cli, tmp_path):
    out = tmp_path / "train"
    code, stdout, err = cli(
        "train",
        "--env",
        CATCH,
        "--teacher",
        "slow",
        "--set",
        "delay=1",
        "--episodes",
        3,
        "--seeds",
        2,
        "--out",
        out,
    )
    assert code == 0, err
    assert stdout.split() == [str(out / "curves.parquet"), str(out / "curves.png")]
    curves = pd.read_parquet(out / "curves.parquet")
    assert set(curves["condition"]) == {"slow(delay=1)"} and len(curves) == 6


def test_cli_sweep_figure3_and_resume(cli, tmp_path):
    out = tmp_path / "fig3"
    code, stdout, err = cli(
        "sweep", "--figure3", "--env", CATCH, "--episodes", 2, "--seeds", 1, "--out", out
    )
    assert code == 0, err
    assert stdout.split() == [str(out / "curves.parquet"), str(out / "figure3.png")]
    assert len(pd.read_parquet(out / "curves.parquet")) == 27 * 2
    code, _, err = cli(
        "sweep",
        "--figure3",
        "--env",
        CATCH,
        "--episodes",
        2,
        "--seeds",
        1,
        "--out",
        out,
        "--resume",
    )
    assert code == 0 and "0/0" in err  # nothing left to train
    code, stdout, _ = cli(
        "sweep",
        "--attribute",
        "accuracy",
        "--values",
        "0.5,0.9",
        "--env",
        CATCH,
        "--episodes",
        2,
        "--seeds",
        1,
        "--out",
        tmp_path / "acc",
    )
    assert code == 0 and stdout.split()[1].endswith("accuracy.png")


@pytest.mark.parametrize(
    "args",
    [
        ["train", "--teacher", "nope"],
        ["train", "--set", "delay"],
        ["train", "--rule", "mixing"],
        ["train", "--rule", "aware", "--belief", "mean"],
        ["train", "--env", "CartPole-v1"],
        ["train", "--env", "NoSuchEnv-v0"],
        ["sweep"],
        ["sweep", "--figure3", "--attribute", "delay", "--values", "1"],
        ["sweep", "--attribute", "delay", "--values", "x"],
    ],
)
def test_cli_train_and_sweep_bad_input_exit_2(cli, tmp_path, args):
    code, _, err = cli(*args, "--episodes", 1, "--seeds", 1, "--out", tmp_path / "x")
    assert code == 2 and err.startswith("error:") and "Traceback" not in err


# ---- benchmarks (smoke runs with tiny settings) --------------------------------------------


def run_benchmark(name, args):
    import runpy
    from pathlib import Path

    script = Path(__file__).parents[2] / "benchmarks" / f"{name}.py"
    return runpy.run_path(str(script), run_name=f"{name}_benchmark")["main"](args)


def test_engine_speed_benchmark_runs_with_tiny_settings():
    report = run_benchmark(
        "engine_speed",
        [
            "--episodes",
            "2",
            "--seeds",
            "1",
            "--big-seeds",
            "2",
            "--repeats",
            "1",
            "--no-figure3",
            "--no-write",
        ],
    )
    assert "agent-steps/s" in report and "Ratio on the same work" in report


def test_figure3_benchmark_runs_with_tiny_settings(tmp_path):
    report = run_benchmark(
        "figure3",
        [
            "--episodes",
            "3",
            "--seeds",
            "2",
            "--figure",
            str(tmp_path / "f.png"),
            "--aware-figure",
            str(tmp_path / "a.png"),
            "--no-write",
        ],
    )
    assert "The paper's claims" in report and (tmp_path / "f.png").exists()
    assert "teacher-aware rule beside shaping" in report and (tmp_path / "a.png").exists()
    assert report.count("| strictness=") == 10  # both tables


# ---- teachers from a posterior file: one draw per run ---------------------------------------


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    import fitted

    return fitted.fit(tmp_path_factory)


def posterior_sweep(source, who, seeds=(0, 1)):
    grid = [
        conditions.Condition("fitted", conditions.teacher(f"{source}:{who}", 5)),
        conditions.Condition("new", conditions.teacher(str(source), 5)),
        conditions.Condition("none", None),
    ]
    return sweep.Sweep(CATCH, grid, seeds, episodes=2)


@pytest.mark.slow
def test_posterior_conditions_draw_one_teacher_per_run_in_both_engines(tiny, tmp_path, monkeypatch):
    from teachermodel.training import engine, reference

    used = {"jax": [], "reference": []}
    jax_train, reference_train = engine.train, reference.train

    def spy_jax(task, teachers, seeds, *args, **kwargs):
        used["jax"] += list(zip(seeds, teachers, strict=True))
        return jax_train(task, teachers, seeds, *args, **kwargs)

    def spy_reference(env, teacher, episodes, seed, *args, **kwargs):
        used["reference"].append((seed, teacher))
        return reference_train(env, teacher, episodes, seed, *args, **kwargs)

    monkeypatch.setattr(engine, "train", spy_jax)
    monkeypatch.setattr(reference, "train", spy_reference)
    who = tiny.study.participants[0]
    curves = {}
    for name in used:
        sw = posterior_sweep(tiny.path, who)
        curves[name] = pd.read_parquet(
            sweep.train_conditions(sw, tmp_path / name, engine=name, progress=False)
        )
        assert used[name] == [(s, t) for (_, s), t in zip(sw.runs, sw.teachers, strict=True)]
    assert used["jax"] == used["reference"]  # both engines train the same teachers
    fitted_, new = (dict(used["jax"][i : i + 2]) for i in (0, 2))
    assert fitted_[0] != fitted_[1] and new[0] != new[1]  # two seeds, two posterior draws
    assert fitted_[0].name.startswith(f"{who}@") and new[0].name.startswith("new@")
    assert fitted_[0] == conditions.teacher(f"{tiny.path}:{who}", 5).draw(0)  # seeded
    runs = curves["jax"].groupby(["condition", "seed"])["teacher"].unique()
    assert runs["fitted", 1].tolist() == [fitted_[1].name] and runs["none", 0].isna().all()
    pd.testing.assert_series_equal(curves["jax"]["teacher"], curves["reference"]["teacher"])
    described = sw.describe()["conditions"][1]["teacher"]  # recorded in OUT/sweep.json
    assert described["draws"]["1"]["name"] == new[1].name


@pytest.mark.slow
def test_resuming_a_posterior_sweep_redraws_the_same_teachers(tiny, tmp_path):
    who = tiny.study.participants[1]
    curves = pd.read_parquet(
        sweep.train_conditions(posterior_sweep(tiny.path, who), tmp_path, progress=False)
    )
    next(iter((tmp_path / "runs").glob("fitted__seed1__*.parquet"))).unlink()
    trained = []
    again = sweep.train_conditions(
        posterior_sweep(tiny.path, who),
        tmp_path,
        resume=True,
        progress=False,
        on_run=lambda c, s: trained.append((c.name, s)),
    )
    assert trained == [("fitted", 1)]
    pd.testing.assert_frame_equal(pd.read_parquet(again), curves)


@pytest.mark.slow
def test_posterior_file_teachers(cli, tmp_path, tiny):
    from teachermodel.training.teacher import SimulatedTeacher

    who = tiny.study.participants[0]
    person = conditions.teacher(f"{tiny.path}:{who}", 5, draw_seed=3)
    assert person.name == who and person.draw(1) == SimulatedTeacher.from_posterior(
        tiny.path, who, seed=np.random.default_rng([3, 1]), n_actions=5
    )
    new = conditions.teacher(str(tiny.path), 5, {"delay": 0.5}).draw(0)
    assert new.name.startswith("new@") and new.attributes.delay == 0.5
    with pytest.raises(StudyError, match="unknown participant"):
        conditions.teacher(f"{tiny.path}:nobody", 5)
    with pytest.raises(StudyError, match="frequency"):
        conditions.teacher(str(tiny.path), 5, {"frequency": 2.0})
    code, _, err = cli(
        "train",
        "--env",
        CATCH,
        "--teacher",
        f"{tiny.path}:{who}",
        "--draw-seed",
        3,
        "--episodes",
        2,
        "--seeds",
        2,
        "--out",
        tmp_path,
    )
    assert code == 0, err
    curves = pd.read_parquet(tmp_path / "curves.parquet")
    assert set(curves["condition"]) == {who}
    assert curves.groupby("seed")["teacher"].first().tolist() == [
        person.draw(0).name,
        person.draw(1).name,
    ]
