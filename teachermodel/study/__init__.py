"""teachermodel.study."""
