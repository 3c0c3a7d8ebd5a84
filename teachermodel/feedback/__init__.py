"""The one implementation of the DESIGN §4b teacher process (JAX; 64-bit enabled on import).

`process` holds the attributes, outcome probabilities, the noise/respond split and the
samplers; `likelihood` the log-densities of observed presses (`latest`, from presses or from
sufficient statistics, and `attribution`). See each module's docstring for the semantics.
"""

from teachermodel.feedback.likelihood import (
    DEFAULT_STRAY_RATE,
    STRAY_LOG_FLOOR,
    LatestStatistics,
    delay_log_density,
    latest_statistics,
    log_density_attribution,
    log_density_latest,
    log_density_latest_from_statistics,
    outcome_log_probabilities,
)
from teachermodel.feedback.process import (
    PERFECT_ORACLE,
    Attributes,
    Noise,
    Presses,
    approval_probability,
    draw_noise,
    outcome_probabilities,
    respond,
    sample_feedback,
    sample_presses,
)

__all__ = [
    "Attributes",
    "PERFECT_ORACLE",
    "Noise",
    "Presses",
    "LatestStatistics",
    "DEFAULT_STRAY_RATE",
    "STRAY_LOG_FLOOR",
    "approval_probability",
    "outcome_probabilities",
    "outcome_log_probabilities",
    "delay_log_density",
    "draw_noise",
    "respond",
    "sample_feedback",
    "sample_presses",
    "log_density_latest",
    "latest_statistics",
    "log_density_latest_from_statistics",
    "log_density_attribution",
]
