"""Posterior files: one NetCDF file per fit (an ArviZ 1.x `xarray.DataTree`, docs/model.md §7).

`assemble` builds a fit's tree from its parts (the MCMC run, prior draws, predictive
statistics, the study's data); `save` writes atomically (a temporary file in the target
folder, then `os.replace`), so a crash or a bad tree never leaves a partial file behind; the
file gets the permissions of any new file (``0o666`` less the umask) and its numeric
variables are compressed (zlib level `COMPRESSION_LEVEL`, lossless: the draws read back bit
for bit).  `load` reopens a file with
`xarray.open_datatree`, checks that it is a `teacher_v2` posterior file this version can read
(groups, coordinates, root attributes, model name and version) and returns it fully loaded in
memory (the file is closed again).  Anything else is a `StudyError` naming the file.

File layout (assembled for `teachermodel.model.fit.fit_study`):

- root attributes `ROOT_ATTRS`: ``teachermodel_version``, ``model_name``, ``model_version``,
  ``prior_mode``, ``likelihood``, ``data_sha256``, ``config`` (JSON), ``seed``,
  ``created_at`` (UTC ISO 8601);
- groups `GROUPS`, each with the coordinates ``participant`` (the original ids) and, where a
  variable has it, ``attribute`` (frequency, delay, strictness, bias, accuracy);
- ``posterior`` and ``prior`` hold every site of `teacher_v2` but the standard normals
  (``z``, ``kappa_z``, …): ``theta`` (the sampled coordinates) and ``attributes`` (the five
  attributes, natural scale) are the participants', ``kappa`` their sharpness;
- ``log_likelihood`` holds ``feedback`` (per participant) and ``feedback_session`` (per
  session).

A `teacher_v1` file (teachermodel 0.1) is rejected with a message that says so.
"""

from __future__ import annotations

import json
import warnings
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from teachermodel import __version__
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model.spec import MODEL_NAME, MODEL_VERSION, RETIRED, SUPPORTED_VERSIONS
from teachermodel.outputs import atomic_file

__all__ = [
    "COMPRESSION_LEVEL",
    "GROUPS",
    "ROOT_ATTRS",
    "SAMPLE_DIMS",
    "assemble",
    "load",
    "save",
    "validate",
]

#: the sample dimensions of every group of draws (posterior, prior, predictive)
SAMPLE_DIMS = ("chain", "draw")

#: groups every posterior file has
GROUPS = (
    "posterior",
    "sample_stats",
    "log_likelihood",
    "observed_data",
    "constant_data",
    "prior",
    "prior_predictive",
    "posterior_predictive",
)
#: attributes of the root node every posterior file has
ROOT_ATTRS = (
    "teachermodel_version",
    "model_name",
    "model_version",
    "prior_mode",
    "likelihood",
    "data_sha256",
    "config",
    "seed",
    "created_at",
)
#: zlib level of every numeric variable (posterior draws are near-incompressible doubles;
#: level 9 saved under 1% more at twice the write time)
COMPRESSION_LEVEL = 4
_ENGINE = "h5netcdf"
#: sites left out of the file: the standard normals (and their centred versions), which
#: ``theta``, ``kappa`` and ``delay_shape`` determine given the population draws
_NOT_SAVED = (
    "z",
    "z_rest",
    "theta_centred",
    "bias_xi",
    "kappa_z",
    "delay_shape_z",
    "delay_shape_eta",
)


def assemble(
    *,
    study,
    data,
    config,
    sampled,
    prior,
    prior_predictive,
    posterior_predictive,
    seed: int,
    band: int,
):
    """A fit's `xarray.DataTree` from its parts (the layout in the module docstring).

    Parameters
    ----------
    study, data
        The `teachermodel.study.logs.Study` and its `teachermodel.study.arrays.StudyData`.
    config
        The fit's `teachermodel.model.config.FitConfig` (recorded as JSON).
    sampled
        The `teachermodel.model.sampling.Sampled` run.
    prior
        Prior draws of the saved sites, shaped [1, draw, ...]
        (`teachermodel.model.predictive.prior_draws`).
    prior_predictive, posterior_predictive
        `xarray.Dataset` of §4a statistics (`teachermodel.model.predictive.statistics`).
    seed, band
        The fit's seed and its recursion's band (root attributes).
    """
    import arviz_base
    import numpyro
    import xarray as xr
    from arviz_base.io_numpyro import MCMCAdapter

    from teachermodel.model.teacher_v2 import DIMS

    actions = data.actions
    coords = _coords(actions)
    # ArviZ's converter would trace the model once with values drawn from the prior (to
    # find observed sites), which compiles NumPyro's LKJ sampler (≈ 8 s CPU) for nothing:
    # we hand it an adapter without the model and add the log-likelihood ourselves.
    adapter = MCMCAdapter(sampled.mcmc)
    adapter.model = None
    tree = arviz_base.from_numpyro(adapter, coords=coords, dims=DIMS)

    def dataset(values, **kw):
        return arviz_base.dict_to_dataset(
            values, coords=coords, dims=DIMS, inference_library=numpyro, **kw
        )

    # each participant's feedback log-likelihood is the sum over their sessions
    per_session = sampled.session_log_likelihood
    sessions_of = np.asarray(actions.session_participant)[:, None] == np.arange(
        actions.n_participants
    )
    groups = {name: tree[name].to_dataset() for name in ("posterior", "sample_stats")}
    groups["posterior"] = groups["posterior"].drop_vars(_NOT_SAVED, errors="ignore")
    groups["sample_stats"] = groups["sample_stats"].drop_vars(
        [v for v in groups["sample_stats"].data_vars if v.startswith("log_likelihood")]
    )
    groups["posterior"].attrs["sampling_time"] = sampled.sampling_time
    groups["log_likelihood"] = dataset(
        {"feedback": per_session @ sessions_of, "feedback_session": per_session},
        skip_event_dims=True,
    )
    groups["prior"] = dataset(prior)
    groups["prior_predictive"] = prior_predictive
    groups["posterior_predictive"] = posterior_predictive
    groups["observed_data"] = _observed_data(data, coords)
    groups["constant_data"] = _constant_data(actions, coords)
    out = xr.DataTree.from_dict(groups)
    out.attrs = {
        "teachermodel_version": __version__,
        "model_name": MODEL_NAME,
        "model_version": MODEL_VERSION,
        "prior_mode": config.prior,
        "likelihood": config.likelihood,
        "sampler": sampled.sampler,
        "attribution_band": int(band),
        "data_sha256": study.sha256,
        "config": json.dumps(config.model_dump(mode="json"), sort_keys=True),
        "seed": int(seed),
        "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "study": str(study.path),
        "chain_method": sampled.chain_method,
        "divergences": int(np.asarray(tree["sample_stats"]["diverging"]).sum()),
    }
    return out


def saved_sites(names) -> list[str]:
    """The sites of ``names`` a posterior file keeps (all but the standard normals)."""
    return [name for name in names if name not in _NOT_SAVED]


def validate(tree, file=None) -> None:
    """Check that ``tree`` is a posterior file this version can read.

    Raises
    ------
    StudyError
        A group, root attribute or coordinate is missing, or the model name or version is not
        one this version knows.
    """
    missing = [g for g in GROUPS if g not in tree.children]
    if missing:
        raise StudyError(
            f"not a complete posterior file: missing group(s) {', '.join(missing)}", file=file
        )
    attrs = tree.attrs
    absent = [a for a in ROOT_ATTRS if a not in attrs]
    if absent:
        raise StudyError(
            f"not a teachermodel posterior file: missing attribute(s) {', '.join(absent)}",
            file=file,
        )
    if attrs["model_name"] in RETIRED:
        raise StudyError(
            f"a {attrs['model_name']} posterior file: {RETIRED[attrs['model_name']]}", file=file
        )
    if attrs["model_name"] != MODEL_NAME:
        raise StudyError(
            f"model '{attrs['model_name']}' is not known to this teachermodel "
            f"(it reads {MODEL_NAME})",
            file=file,
        )
    try:
        version = int(attrs["model_version"])
    except (TypeError, ValueError):
        version = None
    if version not in SUPPORTED_VERSIONS:
        raise StudyError(
            f"{MODEL_NAME} version {attrs['model_version']!s} is not supported by this "
            f"teachermodel (it reads version {', '.join(map(str, SUPPORTED_VERSIONS))}); "
            "refit with this version or install the one that wrote the file",
            file=file,
        )
    posterior = tree["posterior"]
    for coord in ("participant", "attribute"):
        if coord not in posterior.coords:
            raise StudyError(f"posterior group lacks the '{coord}' coordinate", file=file)


def save(tree, path: str | Path) -> Path:
    """Write ``tree`` to ``path`` (compressed NetCDF via h5netcdf) atomically.

    The tree is validated first; the file appears only once it is complete
    (`teachermodel.outputs.atomic_file`), with the permissions of any new file (``0o666``
    less the umask).  A missing parent folder is created.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    validate(tree, file=path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp:
        tree.to_netcdf(tmp, engine=_ENGINE, encoding=_compression(tree))
    return path


def _compression(tree) -> dict:
    """`DataTree.to_netcdf` encoding: zlib for every numeric variable that has dimensions
    (strings and scalars are stored as they are)."""
    encoding = {}
    for node in tree.subtree:
        own = node.to_dataset(inherit=False)
        numeric = [
            name for name, var in own.variables.items() if var.dtype.kind in "biuf" and var.ndim > 0
        ]
        if numeric:
            encoding[node.path] = {
                name: {"zlib": True, "complevel": COMPRESSION_LEVEL} for name in numeric
            }
    return encoding


def load(path: str | Path):
    """Read a posterior file written by `save`; returns an in-memory `xarray.DataTree`.

    Raises
    ------
    StudyError
        The file is missing, not NetCDF, or not a posterior file this version can read.
    """
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise StudyError("posterior file not found", file=path)
    try:
        with warnings.catch_warnings():
            # an HDF5 file that is not NetCDF makes h5netcdf warn about phony dimensions
            # before it fails validation below: one error line, not a warning too
            warnings.simplefilter("ignore", UserWarning)
            with xr.open_datatree(path, engine=_ENGINE) as opened:
                tree = opened.load()
    except (OSError, ValueError, KeyError) as exc:
        raise StudyError(f"not a readable NetCDF posterior file ({exc})", file=path) from None
    validate(tree, file=path)
    return tree


def _coords(actions) -> dict:
    n = actions.n_actions
    return {
        "participant": list(actions.participants),
        "attribute": list(ATTRIBUTES),
        "attribute2": list(ATTRIBUTES),
        "session": np.arange(len(actions.sessions)),
        "action": np.arange(actions.rank.shape[-1]),
        "rank_level": np.arange(n) / (n - 1),
        "outcome": ["+1", "-1", "none"],
    }


def _observed_data(data, coords):
    import xarray as xr

    from teachermodel.study import arrays

    actions, presses, latest = data.actions, data.presses, data.latest
    stats = arrays.section4a_statistics(actions, presses.time, presses.value, presses.mask)
    p = ("participant",)
    data_vars = {name: (p, np.asarray(v)) for name, v in stats.items()}
    data_vars["latest_counts"] = (
        ("participant", "rank_level", "outcome"),
        np.asarray(latest.counts),
    )
    for field in latest._fields[1:]:
        data_vars[f"latest_{field}"] = (p, np.asarray(getattr(latest, field)))
    data_vars["press_time"] = (("session", "press"), np.asarray(presses.time))
    data_vars["press_value"] = (("session", "press"), np.asarray(presses.value))
    data_vars["press_mask"] = (("session", "press"), np.asarray(presses.mask))
    if actions.has_reports:
        reports = np.where(
            np.asarray(actions.report_observed), np.asarray(actions.report_value), np.nan
        )
        data_vars["self_report"] = (("participant", "attribute"), reports)
    keep = {k: coords[k] for k in ("participant", "attribute", "session", "rank_level", "outcome")}
    return xr.Dataset(data_vars, coords=keep)


def _constant_data(actions, coords):
    import xarray as xr

    sa = ("session", "action")
    participants = np.asarray(actions.participants, dtype=object)
    data_vars = {
        "rank": (sa, np.asarray(actions.rank)),
        "optimal": (sa, np.asarray(actions.optimal)),
        "t_start": (sa, np.asarray(actions.t_start)),
        "duration": (sa, np.asarray(actions.duration)),
        "action_mask": (sa, np.asarray(actions.action_mask)),
        "session_participant": (
            ("session",),
            participants[np.asarray(actions.session_participant)],
        ),
        "session_id": (("session",), np.asarray(actions.sessions, dtype=object)),
        "n_actions": ((), actions.n_actions),
    }
    keep = {k: coords[k] for k in ("session", "action")}
    return xr.Dataset(data_vars, coords=keep)
