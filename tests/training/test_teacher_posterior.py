"""`SimulatedTeacher.from_posterior`: a fitted participant or a new person, one draw per call."""

from __future__ import annotations

import fitted
import numpy as np
import pytest

from teachermodel import feedback
from teachermodel.analysis import summary
from teachermodel.errors import StudyError
from teachermodel.training.teacher import SimulatedTeacher

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def test_fitted_participant_is_one_posterior_draw(fit):
    who = fit.study.participants[1]
    teacher = SimulatedTeacher.from_posterior(fit.path, who, seed=4)
    post = fit.tree["posterior"]
    name, at = teacher.name.split("@")
    chain, draw = map(int, at.split("."))
    assert name == who
    here = {"chain": chain, "draw": draw}
    np.testing.assert_allclose(
        teacher.attributes, post["attributes"].isel(here).sel(participant=who).values
    )
    assert teacher.kappa == pytest.approx(float(post["kappa"].isel(here).sel(participant=who)))
    assert teacher.delay_shape == pytest.approx(
        float(post["delay_shape"].isel(here).sel(participant=who))
    )
    assert teacher.n_actions == 5  # from the file's constant_data


def test_same_seed_same_teacher_other_seed_differs(fit):
    who = fit.study.participants[0]
    for participant in (who, None):
        a = SimulatedTeacher.from_posterior(fit.path, participant, seed=11)
        b = SimulatedTeacher.from_posterior(fit.tree, participant, seed=11)
        c = SimulatedTeacher.from_posterior(fit.tree, participant, seed=12)
        assert a == b
        assert a.attributes != c.attributes


def test_new_person_is_in_range(fit):
    kappa_max = summary.model_config(fit.tree).kappa.max
    ids = set(fit.study.participants)
    for seed in range(5):
        t = SimulatedTeacher.from_posterior(fit.tree, seed=seed)
        assert t.name.startswith("new@")
        assert 0.0 < t.attributes.frequency <= 1.0  # F = 1: the point mass
        for field in ("strictness", "bias", "accuracy"):
            assert 0.0 < getattr(t.attributes, field) < 1.0
        assert 0.0 < t.attributes.delay < 60.0
        assert 0.0 < t.kappa <= kappa_max and t.delay_shape > 0.0
        assert t.name.split("@")[0] not in ids


def test_new_person_is_not_a_fitted_one(fit):
    t = SimulatedTeacher.from_posterior(fit.tree, None, seed=3)
    fitted_values = fit.tree["posterior"]["attributes"].values.reshape(-1, 5)
    assert not np.any(np.all(np.isclose(fitted_values, np.array(t.attributes)), axis=1))


def test_teacher_gives_feedback(fit):
    t = SimulatedTeacher.from_posterior(fit.tree, seed=0, n_actions=4)
    assert t.n_actions == 4
    sign, delay = t.feedback(np.linspace(0, 1, 200), np.random.default_rng(0))
    assert set(np.unique(sign)) <= {-1, 0, 1} and np.all(delay >= 0)
    assert isinstance(t.attributes, feedback.Attributes)


def test_unknown_participant_lists_ids(fit):
    with pytest.raises(StudyError, match="unknown participant 'zz'") as info:
        SimulatedTeacher.from_posterior(fit.tree, "zz", seed=0)
    for who in fit.study.participants:
        assert who in str(info.value)


def test_not_a_posterior_file(tmp_path):
    bad = tmp_path / "bad.nc"
    bad.write_text("nope")
    with pytest.raises(StudyError, match="not a readable NetCDF"):
        SimulatedTeacher.from_posterior(bad, seed=0)
