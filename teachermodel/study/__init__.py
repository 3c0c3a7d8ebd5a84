"""Studies: the three tables of a feedback log, validated, as arrays, and simulated.

`schema` (pandera schemas) → `logs` (load and write a study directory) → `arrays` (the
padded JAX arrays a fit reads) and `extract` (the paper's §4.2 statistics:
`teachermodel.study.extract.extract`); `population` (the simulated people), `robot` (the
recorded trajectories they watch) and `simulate` make synthetic studies, the bundled one
among them.

The names below load their modules on first use, so importing this package is instant.
"""

from teachermodel.faces import lazy

__all__ = [
    "Population",
    "SimulatedStudy",
    "Study",
    "StudyConfig",
    "StudyData",
    "bundled_study_path",
    "create_study",
    "from_study",
    "load",
    "load_population",
    "simulate_study",
    "write",
    "write_study",
]

_HOME = {
    "Study": "logs",
    "StudyConfig": "logs",
    "load": "logs",
    "write": "logs",
    "StudyData": "arrays",
    "from_study": "arrays",
    "SimulatedStudy": "simulate",
    "bundled_study_path": "simulate",
    "create_study": "simulate",
    "simulate_study": "simulate",
    "write_study": "simulate",
    "Population": "population",
    "load_population": "population",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
