"""Fit specifications: the priors of a model, read from a versioned TOML file.

The default spec of `teacher_v2` is ``models/fit/teacher_v2.toml``; ``teachermodel fit
--model FILE.toml`` replaces it as a whole.  The file is validated by pydantic models with
``extra="forbid"``, so a misspelt key is an error (`StudyError` naming the file and the key),
never a silently ignored setting.

Everything here is plain Python (no JAX), so loading a spec is instant.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, model_validator

from teachermodel import zoo
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError, from_validation

__all__ = [
    "MODEL_NAME",
    "MODEL_VERSION",
    "SUPPORTED_VERSIONS",
    "AttributePrior",
    "ModelConfig",
    "RETIRED",
    "default_path",
    "load",
]

#: the model family: ``teacher_v2`` replaced ``teacher_v1`` (`RETIRED`), a different model
MODEL_NAME = "teacher_v2"
#: the revision of ``teacher_v2`` (its sites, coordinates and file layout), counted from 1;
#: a change that makes old posterior files unreadable increments it
MODEL_VERSION = 1
#: model versions this package can read back from a posterior file
SUPPORTED_VERSIONS = (1,)
#: models this package no longer fits or reads, and why (named in the error message)
RETIRED = {
    "teacher_v1": "teacher_v1 (point mass at F = 1, bias with a corner at B = ½) was "
    "replaced by teacher_v2 (smooth per-sign response rates) in teachermodel 0.2; "
    "refit the study, or use teachermodel 0.1 to read it"
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AttributePrior(_Strict):
    """Priors of one attribute on its link scale."""

    mu_loc: float
    mu_scale: PositiveFloat
    tau_scale: PositiveFloat
    report_width: PositiveFloat = Field(description="self-report mode: sd of θ around the report")
    report_lower: float = Field(description="reports ≤ this are left-censored")
    report_upper: float = Field(description="reports ≥ this are right-censored")

    @model_validator(mode="after")
    def _bounds(self):
        if not self.report_lower < self.report_upper:
            raise ValueError("report_lower must be below report_upper")
        return self


class AttributePriors(_Strict):
    """The population prior of each attribute (``[attributes.<name>]``)."""

    frequency: AttributePrior
    delay: AttributePrior
    strictness: AttributePrior
    bias: AttributePrior
    accuracy: AttributePrior

    def column(self, field: str) -> list[float]:
        """One field of every attribute, in `ATTRIBUTES` order."""
        return [float(getattr(getattr(self, a), field)) for a in ATTRIBUTES]


class Correlation(_Strict):
    """The LKJ prior on the correlations of θ across participants."""

    lkj_concentration: PositiveFloat


class Kappa(_Strict):
    """The hierarchical prior of each participant's sharpness κ, and its soft cap."""

    mean_loc: float
    mean_scale: PositiveFloat
    sd_scale: PositiveFloat
    max: PositiveFloat


class DelayShape(_Strict):
    """The hierarchical prior of each participant's delay shape σ_δ."""

    mean_loc: float
    mean_scale: PositiveFloat
    sd_scale: PositiveFloat
    parameterization: Literal["non-centred", "centred"] = Field(
        "non-centred",
        description="how log σ_δp is sampled: non-centred by default (the "
        "centred form has a funnel when people's σ_δ are alike: models/fit/teacher_v2.toml)",
    )


class Stray(_Strict):
    """The prior of the stray-press rate (presses that answer no action)."""

    rate_loc: float
    rate_scale: PositiveFloat


class SelfReport(_Strict):
    """The ``self-report`` prior mode: how reports are clipped before the link."""

    clip: float = Field(gt=0.0, lt=0.5)
    delay_floor: PositiveFloat


class Calibration(_Strict):
    """The ``calibrated`` mode's measurement model priors (α, β, ω per attribute)."""

    alpha_scale: PositiveFloat
    beta_loc: float
    beta_scale: PositiveFloat
    omega_shape: PositiveFloat
    omega_rate: PositiveFloat
    bias: Literal["report-informed", "plain"] = Field(
        "report-informed",
        description="how each person's bias slot Δ is sampled: through its report "
        "(logit B = m + s·ξ from the report's normal posterior; no funnel at small ω[bias]) "
        "or plainly in the hierarchy (models/fit/teacher_v2.toml)",
    )


class Hierarchy(_Strict):
    """Which θ slots are sampled centred (the others non-centred)."""

    centred: tuple[Literal["frequency", "delay", "strictness", "bias", "accuracy"], ...] = Field(
        ("delay",),
        description="attributes (θ slots) sampled directly from their population normal "
        "given the others, for everyone; the others non-centred (mu + tau·L·z_p)",
    )

    @model_validator(mode="after")
    def _distinct(self):
        if len(set(self.centred)) != len(self.centred):
            raise ValueError("hierarchy.centred lists an attribute twice")
        return self


class Attribution(_Strict):
    """The ``attribution`` likelihood's band: the longest delay a press may have."""

    max_delay: PositiveFloat = Field(
        8.0,
        description="seconds: a press answers only an action started at most this long "
        "before it (the band of the attribution recursion); older ones leave it a stray",
    )


class ModelConfig(_Strict):
    """A complete fit specification (one TOML file)."""

    model: Literal["teacher_v2"]
    version: int
    attributes: AttributePriors
    correlation: Correlation
    kappa: Kappa
    delay_shape: DelayShape
    stray: Stray
    self_report: SelfReport
    calibration: Calibration
    attribution: Attribution = Attribution()
    hierarchy: Hierarchy = Hierarchy()

    @model_validator(mode="after")
    def _known_version(self):
        if self.version not in SUPPORTED_VERSIONS:
            raise ValueError(
                f"unknown {self.model} version {self.version} "
                f"(this teachermodel knows {', '.join(map(str, SUPPORTED_VERSIONS))})"
            )
        return self


def default_path() -> Path:
    """``models/fit/teacher_v2.toml`` of the model zoo (`teachermodel.zoo`)."""
    return zoo.path("fit", f"{MODEL_NAME}.toml")


def load(path: str | Path | None = None) -> ModelConfig:
    """Read and validate a fit spec; ``None`` reads the default `teacher_v2` spec.

    Raises
    ------
    StudyError
        The file is missing, is not TOML, or has a missing, unknown or invalid key.
    """
    path = default_path() if path is None else Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StudyError("model spec not found", file=path) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise StudyError(f"not a readable TOML file ({exc})", file=path) from None
    if raw.get("model") in RETIRED:
        raise StudyError(f"a {raw['model']} fit spec: {RETIRED[raw['model']]}", file=path)
    try:
        return ModelConfig.model_validate(raw)
    except ValidationError as exc:
        raise from_validation(exc, "key", file=path) from None
