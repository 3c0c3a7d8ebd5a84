"""Fit specifications: the priors of a model, read from a versioned TOML file.

The default spec of `teacher_v1` is ``models/fit/teacher_v1.toml``; ``teachermodel fit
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
from teachermodel.errors import StudyError

__all__ = [
    "ATTRIBUTES",
    "MODEL_NAME",
    "MODEL_VERSION",
    "SUPPORTED_VERSIONS",
    "AttributePrior",
    "ModelConfig",
    "default_path",
    "load",
]

MODEL_NAME = "teacher_v1"
MODEL_VERSION = 2
#: model versions this package can read back from a posterior file (version 2: σ_δ per
#: participant and the point mass at F = 1; version-1 files need the teachermodel that wrote
#: them)
SUPPORTED_VERSIONS = (2,)
#: attribute order of θ (the ``attribute`` coordinate) and the link of each
ATTRIBUTES = ("frequency", "delay", "strictness", "bias", "accuracy")
LINKS = {"frequency": "logit", "delay": "log", "strictness": "logit", "bias": "logit",
         "accuracy": "logit"}
#: per attribute (in ATTRIBUTES order), whether its link is the logit (else the log)
IS_LOGIT = tuple(LINKS[a] == "logit" for a in ATTRIBUTES)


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


class Attributes(_Strict):
    frequency: AttributePrior
    delay: AttributePrior
    strictness: AttributePrior
    bias: AttributePrior
    accuracy: AttributePrior

    def column(self, field: str) -> list[float]:
        """One field of every attribute, in `ATTRIBUTES` order."""
        return [float(getattr(getattr(self, a), field)) for a in ATTRIBUTES]


class Correlation(_Strict):
    lkj_concentration: PositiveFloat


class Kappa(_Strict):
    mean_loc: float
    mean_scale: PositiveFloat
    sd_scale: PositiveFloat
    max: PositiveFloat


class DelayShape(_Strict):
    mean_loc: float
    mean_scale: PositiveFloat
    sd_scale: PositiveFloat
    parameterization: Literal["non-centred", "centred"] = Field(
        "centred", description="how log σ_δp is sampled; centred by default, since every "
        "press's delay informs σ_δ, so each person's is well identified")


class AnswersAll(_Strict):
    enabled: bool = Field(True, description="a point mass at F = 1 (people who answer every "
                          "action) next to the logit-normal frequency")
    share_a: PositiveFloat = Field(1.0, description="Beta(a, b) prior of its population share")
    share_b: PositiveFloat = 1.0
    pseudo_prior: bool = Field(
        False, description="in the F = 1 branch, where the feedback does not inform logit F, "
        "NUTS sees logit F under a pseudo-prior near its F < 1 posterior (Carlin & Chib "
        "1995; exact: `teachermodel.branches.pseudo_prior`), population and calibrated modes")
    pseudo_prior_width: PositiveFloat = Field(
        2.0, description="widening of the binomial approximation of the F < 1 likelihood "
        "of logit F that the pseudo-prior multiplies into the conditional prior")


class BiasSign(_Strict):
    summed_out: bool = Field(
        False, description="sum the sign of logit B (B above or below 0.5) out of the "
        "likelihood, so NUTS sees |logit B| only (population and calibrated prior modes)")


class Stray(_Strict):
    rate_loc: float
    rate_scale: PositiveFloat


class SelfReport(_Strict):
    clip: float = Field(gt=0.0, lt=0.5)
    delay_floor: PositiveFloat


class Calibration(_Strict):
    alpha_scale: PositiveFloat
    beta_loc: float
    beta_scale: PositiveFloat
    omega_shape: PositiveFloat
    omega_rate: PositiveFloat


class Hierarchy(_Strict):
    parameterization: Literal["non-centred", "centred"] = Field(
        "non-centred", description="how θ_p and log κ_p are sampled: as mu + tau·L·z_p "
        "(weakly informed people) or directly from their population normal (long logs)")
    centred_attributes: tuple[Literal["frequency", "delay", "strictness", "bias", "accuracy"],
                              ...] = Field(
        (), description="non-centred only: attributes sampled directly from their normal "
        "given the rest for the people below, the rest as above")
    centred_silent_share: float = Field(
        1.0, ge=0.0, le=1.0, description="centre those attributes for the people whose "
        "feedback leaves at most this share of actions silent (1: everyone)")

    @model_validator(mode="after")
    def _proper_subset(self):
        if len(set(self.centred_attributes)) != len(self.centred_attributes):
            raise ValueError("centred_attributes lists an attribute twice")
        if len(self.centred_attributes) == len(ATTRIBUTES):
            raise ValueError("all five centred: use parameterization = \"centred\"")
        return self


class Attribution(_Strict):
    max_delay: PositiveFloat = Field(
        8.0, description="seconds: a press answers only an action started at most this long "
        "before it (the band of the attribution recursion); older ones leave it a stray")


class ModelConfig(_Strict):
    """A complete fit specification (one TOML file)."""

    model: Literal["teacher_v1"]
    version: int
    attributes: Attributes
    correlation: Correlation
    kappa: Kappa
    delay_shape: DelayShape
    stray: Stray
    self_report: SelfReport
    calibration: Calibration
    attribution: Attribution = Attribution()
    answers_all: AnswersAll = AnswersAll()
    bias_sign: BiasSign = BiasSign()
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
    """``models/fit/teacher_v1.toml`` of the model zoo (`teachermodel.zoo`)."""
    return zoo.path("fit", f"{MODEL_NAME}.toml")


def load(path: str | Path | None = None) -> ModelConfig:
    """Read and validate a fit spec; ``None`` reads the default `teacher_v1` spec.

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
    try:
        return ModelConfig.model_validate(raw)
    except ValidationError as exc:
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        err = errors[0]  # a misspelt key first: it also explains a "missing" one
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        more = f" (and {exc.error_count() - 1} more problems)" if exc.error_count() > 1 else ""
        raise StudyError(f"key '{key}': {err['msg']}{more}", file=path) from None
