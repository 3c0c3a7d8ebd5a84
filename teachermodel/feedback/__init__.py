"""The one implementation of the teacher process (docs/model.md §2) (JAX, in 64 bits:
`teachermodel.configure`).

`process` holds the attributes, outcome probabilities, the noise/respond split and the
samplers; `likelihood` the shared log-density pieces and `latest` from presses;
`statistics` the `latest` sufficient statistics and the likelihood of any assignment's
statistics; `candidates` the actions each press can answer and `attribution` the banded
sum over press → action assignments; `assignment` exact draws of that assignment and their
sufficient statistics.
Modelling choices (details in each docstring):

- a press answers only an action that started strictly before it (t_i < tau, delay > 0);
  the likelihoods need D > 0, the sampler also takes D = 0 (presses exactly at t_i);
- presses that answer no action are *strays*: Poisson at ``stray_rate`` per second (likelihood
  default 1e-3/s, sampler default 0), sign +1 with probability ``stray_plus`` (1/2);
- `latest`: each press answers the latest earlier action, the first one per action counts;
  `attribution`: exact sum over first-in-first-out assignments with delays up to
  ``max_delay`` (attribution >= latest when the latest delays are within it).
"""

from teachermodel.attributes import PERFECT_TEACHER, Attributes
from teachermodel.feedback.assignment import (
    Assignment,
    assignment_statistics,
    sample_assignment,
)
from teachermodel.feedback.attribution import (
    AttributionWeights,
    Recursion,
    attribution_weights,
    forward_filter,
    log_density_attribution,
)
from teachermodel.feedback.candidates import (
    AttributionData,
    attribution_band,
    prepare_attribution,
)
from teachermodel.feedback.likelihood import (
    DEFAULT_STRAY_RATE,
    log_density_latest,
    outcome_log_probabilities,
)
from teachermodel.feedback.process import (
    Noise,
    Presses,
    approval_probability,
    draw_noise,
    frequency_bias,
    outcome_probabilities,
    respond,
    sample_feedback,
    sample_presses,
    sign_rates,
)
from teachermodel.feedback.statistics import (
    LatestStatistics,
    latest_statistics,
    log_density_latest_from_statistics,
)

__all__ = [
    "Attributes",
    "PERFECT_TEACHER",
    "Noise",
    "Presses",
    "LatestStatistics",
    "DEFAULT_STRAY_RATE",
    "approval_probability",
    "frequency_bias",
    "sign_rates",
    "outcome_probabilities",
    "outcome_log_probabilities",
    "draw_noise",
    "respond",
    "sample_feedback",
    "sample_presses",
    "log_density_latest",
    "latest_statistics",
    "log_density_latest_from_statistics",
    "log_density_attribution",
    "attribution_band",
    "AttributionData",
    "AttributionWeights",
    "Recursion",
    "prepare_attribution",
    "attribution_weights",
    "forward_filter",
    "Assignment",
    "sample_assignment",
    "assignment_statistics",
]
