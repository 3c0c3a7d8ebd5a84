"""The Bayesian teacher model and its fits.

`spec` (the fit spec TOML) and `config` (`FitConfig`) → `teacher_v2` (the NumPyro model,
with `selfreport`'s measurement model) → `sampling` (MCMC; `kernel`'s sampler over press
attributions, `progress`'s bar) → `predictive` (prior draws, the §4a statistics of simulated
presses) → `posterior` (the file's assembly, NetCDF I/O); `fit` runs them in order.

The names below load their modules on first use, so importing this package is instant.
"""

from teachermodel.faces import lazy

__all__ = ["FitConfig", "coverage", "fit_study", "load", "make_config", "save"]

_HOME = {
    "FitConfig": "config",
    "make_config": "config",
    "fit_study": "fit",
    "coverage": "predictive",
    "load": "posterior",
    "save": "posterior",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
