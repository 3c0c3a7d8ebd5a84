"""What determines a fit besides the study and the seed: `FitConfig` (recorded in the file).

Plain Python and pydantic (no JAX), so building or validating a config is instant.
"""

from __future__ import annotations

import os
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from teachermodel.errors import from_validation
from teachermodel.model.spec import ModelConfig
from teachermodel.model.spec import load as load_priors

__all__ = ["FitConfig", "chain_devices", "make_config"]


class FitConfig(BaseModel):
    """Everything that determines a fit besides the study and the seed (recorded in the file).

    ``model`` defaults to ``models/fit/teacher_v2.toml``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    prior: Literal["population", "self-report", "calibrated"] = "population"
    likelihood: Literal["auto", "latest", "attribution"] = Field(
        "auto", description="auto: attribution where some press can answer several actions"
    )
    sampler: Literal["gibbs", "nuts"] = Field(
        "gibbs",
        description="for attribution: NUTS within Gibbs over the assignment, or "
        "NUTS on the marginal",
    )
    init: Literal["median", "uniform"] = Field(
        "median",
        description="chain starts: the median of 15 prior draws of each chain's "
        "own, or uniform in [-2, 2] on the unconstrained scale (NumPyro's default)",
    )
    chains: int = Field(4, ge=1)
    warmup: int = Field(1000, ge=1)
    draws: int = Field(1000, ge=1, description="kept draws per chain")
    target_accept: float = Field(0.9, gt=0.0, lt=1.0)
    max_tree_depth: int = Field(10, ge=1, le=15)
    predictive_draws: int = Field(200, ge=1, description="posterior draws simulated for PPC")
    prior_draws: int = Field(500, ge=1)
    model: ModelConfig = Field(default_factory=load_priors)


def chain_devices() -> int:
    """The CPU devices a fit asks for: ``max(4, cores)``, so 4 chains run in parallel."""
    return max(4, os.cpu_count() or 1)


def make_config(model_file=None, **settings) -> FitConfig:
    """A `FitConfig` from keyword settings and an optional model spec file; bad values
    raise `StudyError`."""
    try:
        return FitConfig(model=load_priors(model_file), **settings)
    except ValidationError as exc:
        raise from_validation(exc, "fit setting") from None
