"""Training with simulated teachers.

`teacher` (`SimulatedTeacher`) and `wrappers` (feedback in a gymnasium ``info``) give the
feedback; `qtamer` learns from it (its teacher-aware rule reads the teacher model:
`aware`), run step by step by `reference` or vectorised by `engine`; `conditions`, `sweep`
and `curves` make and summarise sweeps; `robustness`, `outcomes` and `cluster` train
against many posterior teachers, here or on Ray.
"""
