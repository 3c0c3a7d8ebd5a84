"""Training with simulated teachers.

`teacher` (`SimulatedTeacher`) and `wrappers` (feedback in a gymnasium ``info``, one step
lasting `STEP_SECONDS`) give the feedback; `qtamer` learns from it (its teacher-aware rule
reads the teacher model: `aware`), run step by step by `reference` or vectorised by `engine`;
`conditions`, `sweep` and `curves` make and summarise sweeps; `robustness`, `outcomes` and
`cluster` train against many posterior teachers, here or on Ray.

Words, one meaning each in training/: the *perfect teacher* is `SimulatedTeacher.perfect`
(attributes `teachermodel.feedback.PERFECT_TEACHER`); *oracle* survives only as the belief
``"oracle"`` of the teacher-aware rule (``--belief oracle``: believe in the perfect teacher).
The *reference* is the reference loop `teachermodel.training.reference` (and the NumPy rule
of `aware` it runs), the implementation the engine is held against; the comparison runs of a
sweep or a robustness run (the perfect teacher, no teacher) are *baselines*.

The names below load their modules on first use, so importing this package is instant and
changes no JAX setting.
"""

from teachermodel.faces import lazy

__all__ = [
    "STEP_SECONDS",
    "Condition",
    "FeedbackWrapper",
    "Outcome",
    "Plan",
    "PosteriorTeacher",
    "QTamer",
    "QTamerConfig",
    "SimulatedTeacher",
    "Sweep",
    "attribute_sweep",
    "credit_weights",
    "draw_teachers",
    "figure3",
    "list_presets",
    "moving_average",
    "population_mean",
    "posterior_teachers",
    "summarize",
    "train_conditions",
    "train_population",
]

_HOME = {
    "SimulatedTeacher": "teacher",
    "list_presets": "teacher",
    "posterior_teachers": "teacher",
    "STEP_SECONDS": "wrappers",
    "FeedbackWrapper": "wrappers",
    "QTamer": "qtamer",
    "QTamerConfig": "qtamer",
    "credit_weights": "qtamer",
    "population_mean": "aware",
    "Condition": "conditions",
    "PosteriorTeacher": "conditions",
    "attribute_sweep": "conditions",
    "figure3": "conditions",
    "Sweep": "sweep",
    "train_conditions": "sweep",
    "moving_average": "curves",
    "summarize": "curves",
    "Outcome": "robustness",
    "Plan": "robustness",
    "draw_teachers": "robustness",
    "train_population": "robustness",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
