"""The study app: the paper's two interfaces as one local web app.

``teachermodel app STUDY_DIR`` serves a feedback-collection page (the robot replays recorded
CatchSphero trajectories, the participant presses +1/−1) and a slider page (the paper's
"oracle modification": five sliders drive the §4b simulated teacher on the server, starting
at the perfect teacher; the saved values are the self-report; its address is ``/oracle``),
stores everything in ``STUDY_DIR/study.sqlite`` and ``teachermodel app export STUDY_DIR``
writes the §3 study tables.  Modules: `trials` (the recorded trajectories and each
participant's plan), `database` (the SQLite file, its tables and transactions), `store` (the
records and the rules of every write), `server` and `researcher` (the HTTP API), `export`
(the study tables: `teachermodel.app.export.write`), `cli`; the pages are plain HTML/JS in
``static/``.

The names below load their modules on first use, so importing this package (as the
``teachermodel`` command does) is instant and does not load the web stack.
"""

from teachermodel.faces import lazy

__all__ = [
    "ExportTables",
    "Rejected",
    "Robot",
    "Store",
    "Task",
    "create_app",
    "load_robot",
    "load_task",
]

_HOME = {
    "create_app": "server",
    "Store": "store",
    "Rejected": "store",
    "Robot": "trials",
    "Task": "trials",
    "load_robot": "trials",
    "load_task": "trials",
    "ExportTables": "export",
}


__getattr__, __dir__ = lazy(__name__, _HOME)
