"""Figures (matplotlib, Agg). Each function draws one figure from library results and writes
one PNG atomically; none computes anything a notebook could not get from the library.

`style` (`pyplot`, the atomic `save_figure`, colours) is shared by `learning` (learning
curves, the paper's Figure 3), `convergence` (trace and rank plots), `fits` (the fitted
attributes: forest, Figure 5), `predictive` (predictive checks), `selfreports` (self-report
against fitted value) and `robustness` (a robustness run's figures, which `report` writes
with its tables and ``report.md``).

The names below load their modules on first use, so importing this package is instant.
"""

from teachermodel.faces import lazy

__all__ = [
    "calibration",
    "figure5",
    "forest",
    "learning_curves",
    "ppc",
    "pyplot",
    "rank",
    "save_figure",
    "trace",
]

_HOME = {
    "pyplot": "style",
    "save_figure": "style",
    "learning_curves": "learning",
    "trace": "convergence",
    "rank": "convergence",
    "forest": "fits",
    "figure5": "fits",
    "ppc": "predictive",
    "calibration": "selfreports",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
