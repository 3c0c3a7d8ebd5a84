"""teachermodel.analysis."""
