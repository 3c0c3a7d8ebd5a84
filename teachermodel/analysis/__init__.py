"""Reading a fit: `diagnostics` (convergence), `summary` (per-person means and intervals,
new people from the population) and `compare` (LOO, prior → posterior shift, self-reports).

The names below load their modules on first use, so importing this package is instant.
"""

from teachermodel.faces import lazy

__all__ = [
    "Comparison",
    "Diagnostics",
    "Thresholds",
    "check",
    "elpd",
    "fits",
    "new_participant",
    "participants",
    "self_knowledge",
    "shift",
    "spearman",
]

_HOME = {
    "Diagnostics": "diagnostics",
    "Thresholds": "diagnostics",
    "check": "diagnostics",
    "participants": "summary",
    "new_participant": "summary",
    "Comparison": "compare",
    "elpd": "compare",
    "fits": "compare",
    "self_knowledge": "compare",
    "shift": "compare",
    "spearman": "compare",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
