"""teachermodel.model.teacher_v2."""
