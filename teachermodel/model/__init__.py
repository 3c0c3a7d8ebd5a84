"""The Bayesian teacher model and its fits.

`spec` (the fit spec TOML) → `teacher_v2` (the NumPyro model, with `selfreport`'s
measurement model) → `fit` (NUTS, prior and predictive draws) → `posterior` (the NetCDF
file); `predictive` simulates the §4.2 statistics, `progress` shows a fit's progress.
"""
