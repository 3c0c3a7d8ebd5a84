"""The study app: the paper's two interfaces as one local web app.

``teachermodel app STUDY_DIR`` serves a feedback-collection page (the robot replays recorded
CatchSphero trajectories, the participant presses +1/−1) and an oracle-modification page
(five sliders drive the §4b simulated teacher on the server; the saved values are the
self-report), stores everything in ``STUDY_DIR/study.sqlite`` and ``teachermodel app export
STUDY_DIR`` writes the §3 study tables.  Modules: `trials` (the recorded trajectories and
each participant's plan), `store` (SQLite), `server` and `researcher` (the HTTP API),
`export`, `cli`; the pages are plain HTML/JS in ``static/``.
"""

__all__ = ["cli", "export", "researcher", "server", "store", "trials"]
