"""The simulated population (§5, §6.2.2): its file, its true attributes, its self-reports.

The population and the study design live in a versioned TOML file (default
``models/population/study_v1.toml``, every value commented there), read by `load_population`
into a `Population` (pydantic, ``extra="forbid"``) and written back, without comments, by
`format_population`.  `teachermodel.study.simulate` uses it to build a study; this module draws who
the participants are and what they say about themselves.

Teachers
    Each participant's true attributes (F, D, S, B, A), decision sharpness κ and delay shape
    σ_δ are independent draws from the population: per attribute a mixture of normals on the
    link scale (logit for F, S, B, A; log for D, κ, σ_δ), parameterised by the median in
    natural units (`draw_truth`; `build_truth` checks explicit values instead).
Self-reports
    A self-perception model after §6.2.2, per participant with noise ε ~ N(0, 1)
    (`draw_self_reports`):

    - frequency = clip(F + frequency_shift + frequency_sd·ε, 0, 1): the slider stops at "one
      press per action" (1), so people who skip a few actions still mostly report 1;
    - delay = clip(D·delay_shrink + delay_sd·ε, 0, delay_max): delays are under-reported,
      many at the slider's 0 end (≤ 0.01 s);
    - strictness = m + strictness_sd·ε, with the mode m = the high mode with probability
      clip(0.5 + strictness_coupling·(S − strictness_center), 0, 1), else the low one:
      bimodal (around 0.55 and 0.75), weakly related to the truth;
    - bias = B + bias_sd·ε: known fairly well;
    - accuracy = clip(A + accuracy_shift + accuracy_sd·ε, 0, 1): over-reported, many ≥ 0.99;

    every value clipped to its slider range ([0, 1], delay [0, delay_max] s) and rounded to
    the sliders' resolution, 0.001.
Randomness
    Each drawing function takes a `numpy.random.SeedSequence` and spawns one stream per
    participant from it, so the first n participants of a larger study equal a study of n.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from teachermodel import zoo
from teachermodel.attributes import ATTRIBUTES, LOGIT
from teachermodel.errors import StudyError, from_validation

__all__ = [
    "POPULATION_FILE",
    "TRUTH_COLUMNS",
    "Component",
    "Design",
    "Population",
    "SelfPerception",
    "Traits",
    "build_truth",
    "draw_self_reports",
    "draw_truth",
    "format_population",
    "load_population",
]

POPULATION_FILE = zoo.path("population", "study_v1.toml")
"""The default population and study design (the model zoo)."""

TRUTH_COLUMNS = ("participant", *ATTRIBUTES, "kappa", "delay_shape")
"""Columns of ``truth.csv``: the true process parameters of each simulated participant."""

_PARAMETERS = (*ATTRIBUTES, "kappa", "delay_shape")  # in the order they are drawn
_REPORT_DECIMALS = 3  # the sliders' resolution


# ---- the population file ----------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Component(_Strict):
    """One normal component on the link scale: weight, median (natural units), link-scale sd."""

    weight: float = Field(default=1.0, gt=0.0, le=1.0)
    median: float = Field(allow_inf_nan=False)
    sd: float = Field(ge=0.0, allow_inf_nan=False)


class Design(_Strict):
    """The task, the robot and the timing (see `teachermodel.study.simulate`)."""

    env_id: str
    train_episodes: int = Field(ge=0)
    train_alpha: float = Field(gt=0.0, le=1.0)
    train_epsilon: float = Field(ge=0.0, le=1.0)
    record_epsilon: float = Field(ge=0.0, le=1.0)
    trajectories: int = Field(ge=1)
    min_steps: int = Field(ge=1)
    trials: int = Field(ge=1)
    action_duration: float = Field(gt=0.0, allow_inf_nan=False)
    catch_duration: float = Field(gt=0.0, allow_inf_nan=False)
    gap: float = Field(gt=0.0, allow_inf_nan=False)
    stray_rate: float = Field(ge=0.0, allow_inf_nan=False)


class Traits(_Strict):
    """The population: a mixture of link-scale normals per process parameter."""

    frequency: list[Component] = Field(min_length=1)
    delay: list[Component] = Field(min_length=1)
    strictness: list[Component] = Field(min_length=1)
    bias: list[Component] = Field(min_length=1)
    accuracy: list[Component] = Field(min_length=1)
    kappa: list[Component] = Field(min_length=1)
    delay_shape: list[Component] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self) -> Traits:
        for name in _PARAMETERS:
            parts = getattr(self, name)
            total = sum(c.weight for c in parts)
            if not math.isclose(total, 1.0, abs_tol=1e-9):
                raise ValueError(f"{name}: component weights sum to {total}, not 1")
            for c in parts:
                if name in LOGIT:
                    ok = 0.0 < c.median < 1.0 or (c.median in (0.0, 1.0) and c.sd == 0.0)
                    where = "in (0, 1) (0 or 1 only with sd = 0: a point mass)"
                else:
                    ok, where = c.median > 0.0, "> 0"
                if not ok:
                    raise ValueError(f"{name}: median must be {where}, got {c.median}")
        return self


class SelfPerception(_Strict):
    """The self-perception model of the reports (see the module docstring)."""

    frequency_shift: float
    frequency_sd: float = Field(ge=0.0)
    delay_shrink: float = Field(ge=0.0)
    delay_sd: float = Field(ge=0.0)
    delay_max: float = Field(gt=0.0)
    strictness_modes: tuple[float, float]
    strictness_sd: float = Field(ge=0.0)
    strictness_coupling: float
    strictness_center: float = Field(ge=0.0, le=1.0)
    bias_sd: float = Field(ge=0.0)
    accuracy_shift: float
    accuracy_sd: float = Field(ge=0.0)


class Population(_Strict):
    """A population file (format version 1): ``[design]``, ``[attributes]``, ``[self_report]``.

    Unknown keys are errors (pydantic, ``extra="forbid"``).
    """

    version: Literal[1]
    description: str = Field(min_length=1)
    design: Design
    attributes: Traits
    self_report: SelfPerception


def load_population(path=None) -> Population:
    """Read a population file (default `POPULATION_FILE`).

    Raises
    ------
    StudyError
        The file is missing, not TOML, or not a valid population (names the key).
    """
    path = POPULATION_FILE if path is None else Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError("no such population file", file=path) from None
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"not valid TOML: {err}", file=path) from None
    try:
        return Population.model_validate(raw)
    except ValidationError as err:
        raise from_validation(err, "population key", file=path) from None


def format_population(population: Population) -> str:
    """The population as TOML tables (no comments) under ``[population...]``, as
    ``simulation.toml`` records it (``Population.model_validate`` reads the table back)."""
    return _toml_tables(population.model_dump(mode="json"))


# ---- participants -----------------------------------------------------------------------


def draw_truth(traits: Traits, seq: np.random.SeedSequence, ids: list[str]) -> pd.DataFrame:
    """The true parameters of participants ``ids`` drawn from ``traits`` (columns
    `TRUTH_COLUMNS`); one stream spawned from ``seq`` per participant."""
    rows = []
    for who, s in zip(ids, seq.spawn(len(ids)), strict=True):
        g = np.random.default_rng(s)
        row = {"participant": who}
        for name in _PARAMETERS:
            parts = getattr(traits, name)
            u, z = g.random(), g.standard_normal()
            cum = np.cumsum([c.weight for c in parts])
            c = parts[min(int(np.searchsorted(cum, u * cum[-1], side="right")), len(parts) - 1)]
            if name in LOGIT and c.median in (0.0, 1.0):
                row[name] = c.median  # a point mass at the boundary (sd = 0)
            elif name in LOGIT:
                logit = math.log(c.median / (1.0 - c.median)) + c.sd * z
                row[name] = 0.5 + 0.5 * math.tanh(0.5 * logit)
            else:
                row[name] = math.exp(math.log(c.median) + c.sd * z)
        rows.append(row)
    return pd.DataFrame(rows, columns=list(TRUTH_COLUMNS))


def build_truth(attributes: pd.DataFrame, ids: list[str]) -> pd.DataFrame:
    """The truth table of explicit ``attributes`` (one row per id).

    ``attributes`` has the columns ``frequency, delay, strictness, bias, accuracy, kappa,
    delay_shape`` (others are ignored); κ may be ``inf``.

    Raises
    ------
    ValueError
        A column is missing, the row count differs from ``len(ids)``, or a value is out of
        its range.
    """
    missing = [c for c in _PARAMETERS if c not in attributes.columns]
    if missing:
        raise ValueError(f"attributes lack columns {missing}")
    if len(attributes) != len(ids):
        raise ValueError(f"attributes has {len(attributes)} rows for {len(ids)} participants")
    table = attributes[list(_PARAMETERS)].astype(float).reset_index(drop=True)
    unit = table[[c for c in _PARAMETERS if c in LOGIT]].to_numpy()
    finite = table.drop(columns="kappa").to_numpy()
    ok = (
        ((unit >= 0) & (unit <= 1)).all()
        and np.isfinite(finite).all()
        and (table["delay"] >= 0).all()
        and (table["delay_shape"] >= 0).all()
        and (table["kappa"] > 0).all()
    )  # NaN fails every comparison
    if not ok:
        raise ValueError(
            "attributes outside their ranges: probabilities in [0, 1], delay and "
            "delay_shape finite and >= 0, kappa > 0 (inf allowed)"
        )
    table.insert(0, "participant", ids)
    return table


def draw_self_reports(
    truth: pd.DataFrame, model: SelfPerception, seq: np.random.SeedSequence
) -> pd.DataFrame:
    """Self-reports of the participants in ``truth`` under ``model`` (see the module
    docstring); one stream spawned from ``seq`` per participant."""
    rows = []
    for (_, t), s in zip(truth.iterrows(), seq.spawn(len(truth)), strict=True):
        g = np.random.default_rng(s)
        e = g.standard_normal(5)
        high = g.random() < np.clip(
            0.5 + model.strictness_coupling * (t["strictness"] - model.strictness_center), 0, 1
        )
        rows.append(
            {
                "participant": t["participant"],
                "frequency": t["frequency"] + model.frequency_shift + model.frequency_sd * e[0],
                "delay": np.clip(
                    t["delay"] * model.delay_shrink + model.delay_sd * e[1], 0.0, model.delay_max
                ),
                "strictness": model.strictness_modes[int(high)] + model.strictness_sd * e[2],
                "bias": t["bias"] + model.bias_sd * e[3],
                "accuracy": t["accuracy"] + model.accuracy_shift + model.accuracy_sd * e[4],
            }
        )
    reports = pd.DataFrame(rows, columns=["participant", *ATTRIBUTES])
    for name in ("frequency", "strictness", "bias", "accuracy"):
        reports[name] = reports[name].clip(0.0, 1.0)
    return reports.round({name: _REPORT_DECIMALS for name in ATTRIBUTES})


# ---- helpers ----------------------------------------------------------------------------


def _toml_tables(settings: dict, prefix: str = "population") -> str:
    """The population as TOML tables (no comments) under ``[population...]``."""
    scalars = {
        k: v
        for k, v in settings.items()
        if not isinstance(v, dict | list)
        or (isinstance(v, list) and not (v and isinstance(v[0], dict)))
    }
    lines = [f"[{prefix}]"] + [f"{k} = {_toml_value(v)}" for k, v in scalars.items()]
    text = "\n".join(lines) + "\n"
    for key, value in settings.items():
        if isinstance(value, dict):
            text += "\n" + _toml_tables(value, f"{prefix}.{key}")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                text += f"\n[[{prefix}.{key}]]\n" + "".join(
                    f"{k} = {_toml_value(v)}\n" for k, v in item.items()
                )
    return text


def _toml_value(value) -> str:
    """A TOML literal of a str, int, finite float or list of them (JSON spells them alike)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False)
