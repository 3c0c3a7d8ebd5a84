"""One tiny real fit shared by the posterior-file tests (diagnostics, summary, compare,
`SimulatedTeacher.from_posterior`).

`fit(tmp_path_factory)` fits `tests/fitdata.py`'s tiny study (4 participants × 2 sessions
× 15 actions, self-reports with a censored and a missing value) with the ``calibrated``
prior — so every site, the self-knowledge parameters included, is in the file — on 2 chains
× 50 draws, and writes it with `teachermodel.model.posterior.save`.  The fit runs once per test
session: the first process to ask fits and writes the file under pytest's shared base
temporary directory (shared by xdist workers) while holding a lock; the others wait and
read it.  Far too few draws to converge; that is not what these tests check.
"""

from __future__ import annotations

import fcntl
from pathlib import Path
from typing import NamedTuple

import fitdata

SETTINGS = dict(
    prior="calibrated",
    chains=2,
    warmup=50,
    draws=50,
    max_tree_depth=5,
    predictive_draws=4,
    prior_draws=100,
)
SEED = 0

_cache: dict[str, Fitted] = {}


class Fitted(NamedTuple):
    study: object  # teachermodel.study.logs.Study
    path: Path  # the posterior file
    tree: object  # the posterior file, loaded


def _root(tmp_path_factory) -> Path:
    base = tmp_path_factory.getbasetemp()
    # under xdist each worker's basetemp is a child of the session's shared one
    return base.parent if base.name.startswith("popen-gw") else base


def fit(tmp_path_factory) -> Fitted:
    """The shared tiny fit (see the module docstring)."""
    if "fit" in _cache:
        return _cache["fit"]
    from teachermodel.model import posterior

    root = _root(tmp_path_factory) / "tiny_fit"
    root.mkdir(exist_ok=True)
    path = root / "calibrated.nc"
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        study = fitdata.study(root / "study") if not (root / "study").is_dir() else None
        if study is None:
            from teachermodel.study import logs

            study = logs.load(root / "study")
        if not path.is_file():
            from teachermodel.model import fit_study, make_config

            config = make_config(**SETTINGS)
            posterior.save(fit_study(study, config, SEED, progress_bar=False), path)
        fcntl.flock(lock, fcntl.LOCK_UN)
    _cache["fit"] = Fitted(study=study, path=path, tree=posterior.load(path))
    return _cache["fit"]


def replace_groups(tree, **groups):
    """A copy of ``tree`` with some groups replaced by the given `xarray.Dataset` s."""
    import xarray as xr

    parts = {name: tree[name].to_dataset() for name in tree.children}
    parts.update(groups)
    out = xr.DataTree.from_dict(parts)
    out.attrs = dict(tree.attrs)
    return out
