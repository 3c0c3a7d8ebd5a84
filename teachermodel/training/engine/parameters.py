"""A run's parameters in the engine: its teacher, agent config and credit kernel as the
:class:`teachermodel.training.engine.loop.Params` the per-run loop reads.

A run without a teacher gets a teacher that never presses (:data:`SILENT`) and plain
Q-learning; a run under the teacher-aware rule gets its believed outcome table
(:func:`teachermodel.training.aware.outcome_table`) and the step sizes of its belief's kernel.
"""

from __future__ import annotations

import numpy as np

from teachermodel import feedback
from teachermodel.training import aware as believing
from teachermodel.training.engine import loop
from teachermodel.training.qtamer import QTamerConfig, credit_weights
from teachermodel.training.teacher import SimulatedTeacher

__all__ = ["SILENT", "credit", "run_parameters", "uses_aware"]

SILENT = feedback.PERFECT_TEACHER._replace(frequency=0.0)
"""The attributes of the teacher of a run without one: it never presses."""


def credit(teacher, config: QTamerConfig, step_seconds: float) -> np.ndarray:
    """The run's credit kernel (no teacher: no presses, the kernel is irrelevant: ``[1]``)."""
    return np.ones(1) if teacher is None else credit_weights(config, teacher, step_seconds)


def uses_aware(teacher, config: QTamerConfig) -> bool:
    """Whether a run uses the teacher-aware kernel (without a teacher: plain Q-learning)."""
    return teacher is not None and config.rule == "aware"


def run_parameters(
    teacher: SimulatedTeacher | None,
    config: QTamerConfig,
    width: int,
    step_seconds: float,
    n_actions: int,
) -> tuple[loop.Params, bool]:
    """``(params, delayed)``: the run's :class:`~teachermodel.training.engine.loop.Params`
    (step sizes padded with zeros to ``width``) and whether its teacher has a delay."""
    kernel = credit(teacher, config, step_seconds)
    step_size = np.zeros(width)
    aware = uses_aware(teacher, config)
    step_size[: kernel.size] = kernel if aware else config.h_alpha * kernel
    table = believing.outcome_table(config.believed(teacher) if aware else None, n_actions)
    if teacher is None:
        attrs, kappa, shape, delayed = SILENT, np.inf, 0.0, False
    else:
        attrs, kappa, shape = teacher.attributes, teacher.kappa, teacher.delay_shape
        delayed = attrs.delay > 0.0
    shaping, biasing, sharing = config.coefficients if teacher is not None else (0.0,) * 3
    params = loop.Params(
        feedback.Attributes(*(float(v) for v in attrs)),
        float(kappa),
        float(shape),
        shaping,
        biasing,
        sharing,
        config.alpha,
        config.gamma,
        config.epsilon,
        config.q0,
        step_size,
        np.int64(0),
        table,
        np.int64(kernel.size),
        1.0 - config.alpha if config.aware_fade else 1.0,
    )
    return params, delayed
