"""Posterior files: atomic save, load with validation of groups, attributes and version."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
import xarray as xr

from teachermodel.errors import StudyError
from teachermodel.model import posterior

PARTICIPANTS = ["a", "b", "c"]
ATTRIBUTES = ["frequency", "delay", "strictness", "bias", "accuracy"]


def make_tree(**attrs):
    """A small tree with the layout `fit.fit_study` writes (random numbers, no fit)."""
    rng = np.random.default_rng(0)
    coords = {
        "chain": [0, 1],
        "draw": np.arange(4),
        "participant": PARTICIPANTS,
        "attribute": ATTRIBUTES,
    }
    sample = ("chain", "draw")
    post = xr.Dataset(
        {
            "attributes": (sample + ("participant", "attribute"), rng.uniform(size=(2, 4, 3, 5))),
            "mu": (sample + ("attribute",), rng.normal(size=(2, 4, 5))),
        },
        coords=coords,
    )
    per_participant = xr.Dataset(
        {"feedback": (sample + ("participant",), rng.normal(size=(2, 4, 3)))},
        coords={k: coords[k] for k in ("chain", "draw", "participant")},
    )
    groups = {name: post for name in ("posterior", "prior")}
    groups["sample_stats"] = xr.Dataset(
        {"diverging": (sample, np.zeros((2, 4), bool))}, coords={k: coords[k] for k in sample}
    )
    for name in ("log_likelihood", "posterior_predictive", "prior_predictive"):
        groups[name] = per_participant
    groups["observed_data"] = xr.Dataset(
        {"frequency": ("participant", [0.5, 0.6, 0.7])}, coords={"participant": PARTICIPANTS}
    )
    groups["constant_data"] = xr.Dataset({"rank": (("session", "action"), np.ones((2, 3)))})
    tree = xr.DataTree.from_dict(groups)
    tree.attrs = {
        "teachermodel_version": "0.2.0",
        "model_name": "teacher_v2",
        "model_version": 1,
        "prior_mode": "population",
        "likelihood": "latest",
        "data_sha256": "ab" * 32,
        "config": "{}",
        "seed": 0,
        "created_at": "2026-12-12T00:00:00+00:00",
        **attrs,
    }
    return tree


def test_round_trip(tmp_path):
    tree = make_tree()
    path = posterior.save(tree, tmp_path / "sub" / "fit.nc")
    assert path == tmp_path / "sub" / "fit.nc"
    with xr.open_datatree(path, engine="h5netcdf") as raw:
        assert set(posterior.GROUPS) <= set(raw.children)
        assert raw.attrs["model_name"] == "teacher_v2"
    back = posterior.load(path)
    assert back.attrs == tree.attrs
    for group in posterior.GROUPS:
        xr.testing.assert_identical(back[group].to_dataset(), tree[group].to_dataset())
    assert list(back["posterior"].coords["participant"].values) == PARTICIPANTS
    assert list(path.parent.iterdir()) == [path]


def test_load_keeps_no_file_open(tmp_path):
    path = posterior.save(make_tree(), tmp_path / "fit.nc")
    tree = posterior.load(path)
    path.unlink()  # data were read into memory
    assert float(tree["posterior"]["mu"].sum()) == pytest.approx(
        float(make_tree()["posterior"]["mu"].sum())
    )


def _write_raw(tree, path):
    tree.to_netcdf(path, engine="h5netcdf")
    return path


def test_missing_group_is_rejected(tmp_path):
    tree = make_tree()
    groups = {k: v.to_dataset() for k, v in tree.children.items() if k != "log_likelihood"}
    broken = xr.DataTree.from_dict(groups)
    broken.attrs = tree.attrs
    path = _write_raw(broken, tmp_path / "fit.nc")
    with pytest.raises(StudyError, match="missing group.*log_likelihood") as info:
        posterior.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "attrs, message",
    [
        ({"model_version": 99}, "version 99 is not supported"),
        ({"model_name": "teacher_v9"}, "teacher_v9"),
        ({"model_name": "teacher_v1"}, "replaced by teacher_v2 .* refit"),
    ],
)
def test_unknown_model_or_version_is_rejected(tmp_path, attrs, message):
    path = _write_raw(make_tree(**attrs), tmp_path / "fit.nc")
    with pytest.raises(StudyError, match=message):
        posterior.load(path)


def test_missing_attribute_is_rejected(tmp_path):
    tree = make_tree()
    del tree.attrs["data_sha256"]
    path = _write_raw(tree, tmp_path / "fit.nc")
    with pytest.raises(StudyError, match="data_sha256"):
        posterior.load(path)


def test_missing_or_foreign_files_are_rejected(tmp_path):
    with pytest.raises(StudyError, match="not found"):
        posterior.load(tmp_path / "absent.nc")
    junk = tmp_path / "junk.nc"
    junk.write_text("not a netcdf file")
    with pytest.raises(StudyError, match="not a readable NetCDF"):
        posterior.load(junk)


def test_save_rejects_an_incomplete_tree_without_writing(tmp_path):
    tree = make_tree()
    del tree.attrs["seed"]
    with pytest.raises(StudyError, match="seed"):
        posterior.save(tree, tmp_path / "fit.nc")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path):
    path = posterior.save(make_tree(), tmp_path / "fit.nc")
    before = path.read_bytes()
    bad = make_tree(config={"not": "serialisable as a NetCDF attribute"})
    with pytest.raises(TypeError):
        posterior.save(bad, path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]
    with pytest.raises(TypeError):
        posterior.save(bad, tmp_path / "new.nc")
    assert list(tmp_path.iterdir()) == [path]


def test_file_mode_follows_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        path = posterior.save(make_tree(), tmp_path / "fit.nc")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    path = posterior.save(make_tree(), tmp_path / "fit.nc")  # replaced: the umask of now
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~old


def test_numeric_variables_are_compressed_losslessly(tmp_path):
    import h5py

    tree = make_tree()
    path = posterior.save(tree, tmp_path / "fit.nc")
    with h5py.File(path) as f:
        assert f["posterior/attributes"].compression == "gzip"
        assert f["posterior/attributes"].compression_opts == posterior.COMPRESSION_LEVEL
        assert f["sample_stats/diverging"].compression == "gzip"
    back = posterior.load(path)
    np.testing.assert_array_equal(
        back["posterior"]["attributes"].values, tree["posterior"]["attributes"].values
    )
