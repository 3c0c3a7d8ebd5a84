"""The study app's HTML pages: one shell (``static/page.html``: the head, the heading, the
shared and the page's own script) around each page's ``<main>`` (``static/NAME.html``)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from string import Template

__all__ = ["PAGES", "STATIC", "render"]

STATIC = Path(str(resources.files("teachermodel.app").joinpath("static")))
"""The folder of the app's static files (served at ``/static``)."""

PAGES = {
    "feedback": ("Teach the robot — feedback", "Teach the robot: is each move good or bad?"),
    "oracle": (
        "Teach the robot — your simulated teacher",
        "Make the simulated teacher give feedback the way you did",
    ),
    "researcher": ("teachermodel study app — researcher", "Study app — researcher"),
}
"""Each page's ``(title, heading)``; its ``<main>`` is ``static/NAME.html``, its script
``static/NAME.js`` (the slider page's name is the paper's "oracle modification")."""


def render(name: str) -> str:
    """The whole HTML of page ``name`` (one of `PAGES`)."""
    title, heading = PAGES[name]
    shell = Template((STATIC / "page.html").read_text(encoding="utf-8"))
    main = (STATIC / f"{name}.html").read_text(encoding="utf-8")
    return shell.substitute(title=title, heading=heading, main=main, name=name)
