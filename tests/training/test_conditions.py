"""Teacher conditions: the Figure-3 grid, ``--teacher`` words, posterior teachers per run."""

from __future__ import annotations

import numpy as np
import pytest

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.training import conditions, sweep
from teachermodel.training.teacher import SimulatedTeacher


def test_figure3_grid_varies_one_attribute_at_a_time():
    grid = conditions.figure3(6)
    assert [c.name for c in grid[:2]] == ["perfect", "none"]
    assert len(grid) == 2 + 5 * 5 and grid[1].teacher is None
    perfect = dict(feedback.PERFECT_TEACHER._asdict())
    for c in grid[2:]:
        changed = {k: v for k, v in c.teacher.attributes._asdict().items() if v != perfect[k]}
        assert changed == {c.attribute: c.value}
        assert c.teacher.delay_shape == (
            conditions.FIGURE3_DELAY_SHAPE if c.attribute == "delay" else 0.0
        )
        assert c.teacher.kappa == np.inf and c.teacher.n_actions == 6
        assert c.teacher_for(0) is c.teacher and c.teacher_for(1) is c.teacher  # fixed
    assert {c.attribute for c in grid[2:]} == set(ATTRIBUTES)


def test_teacher_words_and_settings():
    assert conditions.teacher("none", 6) is None
    slow = conditions.teacher("perfect", 6, {"delay": 2.0, "delay_shape": 0.2})
    assert slow.attributes.delay == 2.0 and slow.delay_shape == 0.2
    assert conditions.parse_settings(["delay=2", " kappa = 5"]) == {"delay": 2.0, "kappa": 5.0}
    assert conditions.parse_values("0.1, 0.5") == [0.1, 0.5]
    perfect = conditions.teacher("perfect", 6)
    for bad in (
        lambda: conditions.parse_settings(["delay"]),
        lambda: conditions.parse_values("a,b"),
        lambda: conditions.teacher("nope", 6),
        lambda: conditions.teacher("none", 6, {"d": 1}),
        lambda: conditions.teacher("perfect", 6, {"frequency": 2.0}),
        lambda: conditions.teacher("perfect", 6, {"colour": 1.0}),
        lambda: conditions.attribute_sweep(None, "delay", [1.0]),
        lambda: conditions.attribute_sweep(perfect, "mood", [1.0]),
        lambda: sweep.env_id("NoSuchEnv-v0"),
    ):
        with pytest.raises(StudyError):
            bad()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    import fitted

    return fitted.fit(tmp_path_factory)


@pytest.mark.slow
def test_posterior_teacher_draws_one_teacher_per_seed(tiny):
    who = tiny.study.participants[0]
    for participant in (who, None):
        source = conditions.PosteriorTeacher(tiny.tree, participant, 5)
        draws = [source.draw(seed) for seed in (0, 1, 2)]
        assert [source.draw(seed) for seed in (0, 1, 2)] == draws  # same seed, same teacher
        assert len({t.attributes for t in draws}) == 3  # other seeds, other teachers
        assert draws[0] == SimulatedTeacher.from_posterior(
            tiny.tree, participant, seed=np.random.default_rng([0, 0]), n_actions=5
        )
        assert all(t.name.startswith(f"{source.name}@") for t in draws)
        other = conditions.PosteriorTeacher(tiny.tree, participant, 5, draw_seed=1)
        assert other.draw(0).attributes != draws[0].attributes
    assert conditions.PosteriorTeacher(tiny.tree, None, 5).name == "new"


@pytest.mark.slow
def test_posterior_teacher_changes_and_attribute_sweep(tiny):
    who = tiny.study.participants[1]
    source = conditions.PosteriorTeacher(tiny.tree, who, 5, (("delay", 0.5),))
    bold = source.replace(bias=1.0, delay=0.7)
    drawn = bold.draw(4)
    assert drawn.attributes.bias == 1.0 and drawn.attributes.delay == 0.7
    assert drawn.name.endswith("*") and drawn.kappa == source.draw(4).kappa
    grid = conditions.attribute_sweep(source, "bias", [0.0, 1.0])
    assert [c.name for c in grid] == ["base", "none", "bias=0", "bias=1"]
    assert grid[3].teacher_for(2).attributes.bias == 1.0
    for bad in (
        lambda: conditions.PosteriorTeacher(tiny.tree, "nobody", 5),
        lambda: conditions.attribute_sweep(source, "frequency", [2.0]),
    ):
        with pytest.raises((StudyError, ValueError)):
            bad()
