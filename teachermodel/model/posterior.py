"""Posterior files: one NetCDF file per fit (an ArviZ 1.x `xarray.DataTree`, docs/model.md §7).

`save` writes atomically (a temporary file in the target folder, then `os.replace`), so a
crash or a bad tree never leaves a partial file behind; the file gets the permissions of any
new file (``0o666`` less the umask) and its numeric variables are compressed (zlib level
`COMPRESSION_LEVEL`, lossless: the draws read back bit for bit).  `load` reopens a file with
`xarray.open_datatree`, checks that it is a `teacher_v2` posterior file this version can read
(groups, coordinates, root attributes, model name and version) and returns it fully loaded in
memory (the file is closed again).  Anything else is a `StudyError` naming the file.

File layout (written by `teachermodel.model.fit.fit_study`):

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

import warnings
from pathlib import Path

from teachermodel.errors import StudyError
from teachermodel.model.spec import MODEL_NAME, RETIRED, SUPPORTED_VERSIONS
from teachermodel.outputs import atomic_file

__all__ = ["COMPRESSION_LEVEL", "GROUPS", "ROOT_ATTRS", "SAMPLE_DIMS", "load", "save", "validate"]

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
        raise StudyError(f"a {attrs['model_name']} posterior file: "
                         f"{RETIRED[attrs['model_name']]}", file=file)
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
        numeric = [name for name, var in own.variables.items()
                   if var.dtype.kind in "biuf" and var.ndim > 0]
        if numeric:
            encoding[node.path] = {name: {"zlib": True, "complevel": COMPRESSION_LEVEL}
                                   for name in numeric}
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
