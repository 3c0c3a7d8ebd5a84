"""What every figure of the package shares: matplotlib on the Agg backend (`pyplot`), the
atomic PNG write (`save_figure`), a posterior file's settings for titles (`fit_label`) and
the colours of the baseline teachers and the units of what the figures show (`UNITS`)."""

from __future__ import annotations

from pathlib import Path

from teachermodel.outputs import atomic_file

__all__ = [
    "BASE_COLOR",
    "NONE_COLOR",
    "PERFECT_COLOR",
    "UNITS",
    "fit_label",
    "pyplot",
    "save_figure",
]

PERFECT_COLOR = "tab:red"
"""The perfect teacher's colour in the figures of training runs (learning curves,
robustness); the attribute panels of `teachermodel.plots.fits` mark its values in black."""
NONE_COLOR = "0.35"
"""The no-teacher baseline's colour (dashed)."""
BASE_COLOR = "black"
"""Any other baseline teacher's colour (dotted), e.g. an attribute sweep's ``"base"``."""

UNITS = {
    "frequency": "responses per action",
    "delay": "mean delay (s)",
    "strictness": "rank threshold (1 = optimal only)",
    "bias": "0 negative … 0.5 none … 1 positive",
    "accuracy": "P(intended sign)",
    "mu": "population mean of θ (link scale)",
    "tau": "population sd of θ (link scale)",
    "kappa_mean": "mean of log κ",
    "kappa_sd": "sd of log κ",
    "delay_shape_mean": "mean of log σ_δ",
    "delay_shape_sd": "sd of log σ_δ",
    "stray_rate": "stray presses per s",
    "report_alpha": "report intercept α (link)",
    "report_beta": "report slope β",
    "report_omega": "report scatter ω (link)",
}
"""The axis units of the five attributes (natural scale) and of the population variables."""


def pyplot():
    """`matplotlib.pyplot` on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fit_label(tree) -> str:
    """One line naming a posterior file's prior, likelihood, chains and draws (for titles)."""
    post = tree["posterior"]
    return (
        f"{tree.attrs.get('prior_mode', '?')} prior, {tree.attrs.get('likelihood', '?')} "
        f"likelihood, {post.sizes['chain']} chains × {post.sizes['draw']} draws"
    )


def save_figure(fig, path: str | Path, *, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` as PNG atomically and close it.

    The figure is drawn to a hidden temporary file in the target folder (created when
    missing), then renamed over ``path``, so a failed draw never leaves a partial PNG.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; closed afterwards, also on failure.
    path : str or Path
        The PNG to write.
    dpi : int
        Resolution.

    Returns
    -------
    Path
        ``path``.
    """
    plt = pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
