"""``python -m teachermodel``."""

from teachermodel.cli import run

run()
