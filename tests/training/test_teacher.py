"""SimulatedTeacher: presets, the perfect-teacher invariant, and outcome frequencies."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from teachermodel import envs, feedback
from teachermodel.errors import StudyError
from teachermodel.training.teacher import PRESET_DIR, SimulatedTeacher, list_presets

EXPECTED_PRESETS = {
    "perfect",
    "sparse",
    "slow",
    "lenient",
    "positive_biased",
    "error_prone",
    "typical",
}


@pytest.fixture(scope="module")
def taxi_q():
    return envs.q_star(envs.taxi_id())


def test_presets_are_bundled():
    assert EXPECTED_PRESETS <= set(list_presets())


@pytest.mark.parametrize("name", sorted(EXPECTED_PRESETS))
def test_each_preset_loads_with_values_in_range(name):
    t = SimulatedTeacher.from_preset(name, n_actions=6)
    a = t.attributes
    assert t.name == name and t.n_actions == 6
    assert all(0.0 <= v <= 1.0 for v in (a.frequency, a.strictness, a.bias, a.accuracy))
    assert a.delay >= 0.0 and t.delay_shape >= 0.0 and t.kappa > 0.0
    # Every preset file documents itself: a version, a description, a comment on each value.
    text = (PRESET_DIR / f"{name}.toml").read_text()
    assert "version = 1" in text and "description = " in text
    for key in (*feedback.Attributes._fields, "kappa", "delay_shape"):
        lines = [ln for ln in text.splitlines() if ln.startswith(f"{key} =")]
        assert len(lines) == 1, key
        i = text.splitlines().index(lines[0])
        above = text.splitlines()[i - 1]
        assert "#" in lines[0] or above.startswith("#"), f"{name}: {key} is not commented"


def test_perfect_preset_is_the_perfect_teacher():
    t = SimulatedTeacher.from_preset("perfect", n_actions=6)
    assert t.attributes == feedback.PERFECT_TEACHER and math.isinf(t.kappa)
    assert t == SimulatedTeacher.perfect(6)


def test_typical_preset_matches_the_study():
    a = SimulatedTeacher.from_preset("typical", n_actions=5).attributes
    assert 0.7 <= a.frequency <= 0.9 and 0.6 <= a.delay <= 0.9
    assert 0.5 <= a.strictness <= 0.7 and 0.55 <= a.bias <= 0.6 and 0.7 <= a.accuracy <= 0.8


def test_unknown_preset_lists_the_available_ones():
    with pytest.raises(StudyError, match="unknown teacher preset 'perfekt'.*perfect.*typical"):
        SimulatedTeacher.from_preset("perfekt", n_actions=6)


def _write_preset(tmp_path, text):
    (tmp_path / "mine.toml").write_text(text)
    return tmp_path


GOOD = """version = 1
description = "test"
kappa = inf
delay_shape = 0.0
[attributes]
frequency = 1.0
delay = 0.0
strictness = 1.0
bias = 0.5
accuracy = 1.0
"""


def test_preset_from_another_directory(tmp_path):
    d = _write_preset(tmp_path, GOOD)
    assert list_presets(d) == ["mine"]
    assert SimulatedTeacher.from_preset("mine", n_actions=4, directory=d).kappa == math.inf


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("frequency = 1.0", "frequncy = 1.0", "frequncy"),  # misspelt key
        ("kappa = inf", "kapa = inf", "kapa"),  # misspelt top-level key
        ("accuracy = 1.0", "accuracy = 1.5", "accuracy"),  # out of range
        ("kappa = inf", "kappa = nan", "kappa"),
        ("kappa = inf", "kappa = 0.0", "kappa"),
        ("version = 1", "version = 2", "version 2 is not supported"),
        ("delay = 0.0", "delay = -1.0", "delay"),
    ],
)
def test_bad_preset_file_is_a_study_error(tmp_path, old, new, match):
    d = _write_preset(tmp_path, GOOD.replace(old, new))
    with pytest.raises(StudyError, match=match) as err:
        SimulatedTeacher.from_preset("mine", n_actions=6, directory=d)
    assert "mine.toml" in str(err.value)


def test_invalid_toml_is_a_study_error(tmp_path):
    d = _write_preset(tmp_path, GOOD + "this is not toml\n")
    with pytest.raises(StudyError, match="not valid TOML"):
        SimulatedTeacher.from_preset("mine", n_actions=6, directory=d)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_actions": 1},
        {"kappa": 0.0},
        {"kappa": math.nan},
        {"delay_shape": -0.1},
        {"attributes": feedback.PERFECT_TEACHER._replace(bias=1.2)},
        {"attributes": feedback.PERFECT_TEACHER._replace(delay=-1.0)},
    ],
)
def test_constructor_rejects_out_of_range_values(kwargs):
    base = {"attributes": feedback.PERFECT_TEACHER, "n_actions": 6}
    with pytest.raises(ValueError):
        SimulatedTeacher(**(base | kwargs))


def test_replace_changes_attributes_and_fields():
    t = SimulatedTeacher.from_preset("perfect", n_actions=6)
    u = t.replace(delay=3.0, kappa=5.0)
    assert u.attributes.delay == 3.0 and u.kappa == 5.0 and u.name == "custom"
    assert t.attributes.delay == 0.0  # frozen: the original is unchanged


def test_perfect_teacher_on_taxi_labels_exactly_the_optimal_actions(taxi_q):
    env = gym.make(envs.taxi_id())
    rank, optimal = envs.action_ranks(taxi_q)
    teacher = SimulatedTeacher.from_preset("perfect", n_actions=env.action_space.n)
    rng = np.random.default_rng(0)
    env.action_space.seed(1)
    state, _ = env.reset(seed=2)
    n_optimal = 0
    for _ in range(600):
        action = env.action_space.sample()
        sign, delay = teacher.feedback(rank[state, action], rng)
        assert sign == (1 if optimal[state, action] else -1)  # nothing skipped
        assert delay == 0.0
        n_optimal += bool(optimal[state, action])
        state, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            state, _ = env.reset()
    assert 0 < n_optimal < 600  # both labels were exercised
    # The batch path agrees on every (state, action) of the task at once.
    sign, delay = teacher.feedback(rank, rng)
    np.testing.assert_array_equal(sign, np.where(optimal, 1, -1))
    np.testing.assert_array_equal(delay, 0.0)


def test_outcome_frequencies_match_outcome_probabilities():
    teacher = SimulatedTeacher(
        attributes=feedback.Attributes(0.8, 0.7, 0.6, 0.6, 0.75),
        n_actions=6,
        kappa=8.0,
        delay_shape=0.4,
    )
    n = 20_000
    grid = np.linspace(0.0, 1.0, 6)
    sign, delay = teacher.feedback(np.repeat(grid, n).reshape(6, n), np.random.default_rng(7))
    probs = np.stack(teacher.outcome_probabilities(grid))  # [3, 6]: +1, -1, none
    observed = np.stack([(sign == v).mean(axis=1) for v in (1, -1, 0)])
    tolerance = 5.0 * np.sqrt(probs * (1.0 - probs) / n) + 1e-12
    assert np.all(np.abs(observed - probs) <= tolerance), (observed, probs)
    # Delays: positive exactly where there is a press, mean D seconds.
    assert np.all((delay > 0) == (sign != 0))
    pressed = delay[sign != 0]
    assert abs(pressed.mean() - 0.7) < 5.0 * pressed.std() / math.sqrt(pressed.size)


def test_scalar_and_batch_shapes():
    t = SimulatedTeacher.from_preset("typical", n_actions=6)
    rng = np.random.default_rng(0)
    sign, delay = t.feedback(0.8, rng)
    assert type(sign) is int and type(delay) is float
    sign, delay = t.feedback(np.full((2, 3), 0.8), rng)
    assert sign.shape == delay.shape == (2, 3) and sign.dtype == np.int64
    with pytest.raises(TypeError, match="Generator"):
        t.feedback(0.8, 0)


def test_same_generator_seed_gives_the_same_feedback():
    t = SimulatedTeacher.from_preset("typical", n_actions=6)
    r = np.linspace(0, 1, 50)
    a = t.feedback(r, np.random.default_rng(3))
    b = t.feedback(r, np.random.default_rng(3))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_jax_path_has_the_same_distribution():
    import jax

    t = SimulatedTeacher.from_preset("typical", n_actions=6)
    n = 20_000
    grid = np.linspace(0.0, 1.0, 6)
    ranks = np.repeat(grid, n).reshape(6, n)
    sample = jax.jit(t.feedback_jax)  # traceable; one compilation serves both calls
    sign, delay = (np.asarray(x) for x in sample(jax.random.key(0), ranks))
    assert sign.shape == delay.shape == (6, n)
    probs = np.stack(t.outcome_probabilities(grid))
    observed = np.stack([(sign == v).mean(axis=1) for v in (1, -1, 0)])
    tolerance = 5.0 * np.sqrt(probs * (1.0 - probs) / n) + 1e-12
    assert np.all(np.abs(observed - probs) <= tolerance)
    assert np.all((delay > 0) == (sign != 0))
    # Deterministic given the key.
    np.testing.assert_array_equal(np.asarray(sample(jax.random.key(0), ranks)[0]), sign)
